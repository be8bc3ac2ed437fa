# One device-tool call: train the panodp and dpd variants side by side on one GPU (same config family, same
# iteration count, same wall clock), each warm-started from its shipped policy unless INIT=0. Run dirs -> $OUT/runs.
#   ITERS=K MINUTES=M CFG_SUFFIX=_gpu bash bench/gpu_train.sh
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O/runs
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.45}
for v in ${VARIANTS:-panodp dpd}; do
  init=""; [ "${INIT:-1}" = 1 ] && init="--init assets/policies/$v"
  python3 -m panodp_mjx.cli train --config $v${CFG_SUFFIX:-_gpu} --out $O/runs/$v --iters ${ITERS:-300} \
    --minutes ${MINUTES:-8} $init > $O/train_$v.log 2>&1 &
done
wait
for v in ${VARIANTS:-panodp dpd}; do grep -v -i warp $O/train_$v.log | tr '\r' '\n' | grep -v "it/s\]$" | tail -6; done
