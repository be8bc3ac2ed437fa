# One device-tool call: train the panodp and dpd variants side by side on one GPU (same config family, same
# iteration count, same wall clock), each warm-started from its shipped policy unless INIT=0.
#   ITERS=K MINUTES=M CFG_SUFFIX=_gpu bash bench/gpu_train.sh
# STOP_AT=J stops at iteration J of a K-iteration run (cosine schedule of length K; a resumable, partial run).
# Without ITERS, the iteration count (and so the cosine schedule's length) is fitted to MINUTES from the iteration
# time that bench/gpu_bench.sh left in runs/gpu/train_iter.json on the same warm machine (two runs share the GPU).
# Run dirs go to runs/gpu/<variant> (kept on the warm machine for bench/gpu_stress.sh) and are copied to $OUT/runs.
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O/runs runs/gpu
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.45}
M=${MINUTES:-8}
if [ -z "$ITERS" ] && [ -f runs/gpu/train_iter.json ]; then
  ITERS=$(python3 -c "import json; r = json.load(open('runs/gpu/train_iter.json'))
print(max(20, min(${MAX_ITERS:-300}, int(($M * 60 - 1.5 * r['first_iter_s']) * 0.9 / (${SHARE:-1.8} * r['iter_s_median'])))))")
fi
ITERS=${ITERS:-300}; echo "iterations: ${STOP_AT:-$ITERS} of $ITERS in at most $M min per variant" | tee $O/train_plan.txt
for v in ${VARIANTS:-panodp dpd}; do
  init=""; [ "${INIT:-1}" = 1 ] && init="--init assets/policies/$v"
  sed "s/^iters: .*/iters: $ITERS/" train/configs/$v${CFG_SUFFIX:-_gpu}.yaml > runs/gpu/$v${CFG_SUFFIX:-_gpu}.yaml
  rm -rf runs/gpu/$v
  python3 -m panodp_mjx.cli train --config runs/gpu/$v${CFG_SUFFIX:-_gpu}.yaml --out runs/gpu/$v --iters ${STOP_AT:-$ITERS} \
    --minutes $M $init > $O/train_$v.log 2>&1 &
done
wait
for v in ${VARIANTS:-panodp dpd}; do
  cp -r runs/gpu/$v $O/runs/
  grep -v -i warp $O/train_$v.log | tr '\r' '\n' | grep -v "it/s\]$" | tail -6
done
