# One device-tool call (~8.5 min): issue #3 target 6c, plus (RENDER=1) the N = 512 video simulation of issue #5.
# RENDER=1 first simulates the CPU video's N = 512 circle-swap command with the shipped PanoDP policy and saves
# the trajectory (rendered locally with --trajectory). Then panodp and dpd train from scratch side by side on the
# GPU (_fast configs) for ITERS iterations each (or until MINUTES); everything is bundled into $OUT/bundle.tgz.
# Without ITERS, one iteration of the _fast config is timed first and ITERS is fitted to MINUTES.
#   RENDER=1 ITERS=400 MINUTES=6.5 bash bench/gpu_6c.sh
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O runs/gpu; date -u +%FT%TZ | tee $O/date.txt
export PYTHONUNBUFFERED=1
if [ "${RENDER:-0}" = 1 ]; then
  bash bench/gpu_render_sim.sh
  date -u +%FT%TZ | tee -a $O/date.txt
fi
if [ -z "$ITERS" ]; then
  XLA_PYTHON_CLIENT_MEM_FRACTION=0.45 timeout -s INT 90 python3 bench/bench_train.py --config panodp_fast \
    --batch 256 --horizon 100 --iters 3 --json $O/train_iter_fast.json 2>&1 | grep -v -i warp | tee $O/log.txt
  cp $O/train_iter_fast.json runs/gpu/train_iter.json
fi
ITERS=$ITERS INIT=0 CFG_SUFFIX=_fast MAX_ITERS=${MAX_ITERS:-3000} MINUTES=${MINUTES:-7.5} bash bench/gpu_train.sh 2>&1 \
  | tee -a $O/log.txt
date -u +%FT%TZ | tee -a $O/date.txt
KEEP="traj_panodp_n512.npz*" bash bench/gpu_pack.sh
