# One short device-tool call (~6.5 min) for a nearly spent device budget: the N = 512 video simulation (issue #5)
# and a from-scratch run of the shipped policy's config (panodp_cpu) for up to MINUTES (issue #3, 6c), bundled.
#   T_RENDER=140 MINUTES=3 bash bench/gpu_short.sh
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O runs/gpu; date -u +%FT%TZ | tee $O/date.txt
export PYTHONUNBUFFERED=1
T_RENDER=${T_RENDER:-140} bash bench/gpu_render_sim.sh
date -u +%FT%TZ | tee -a $O/date.txt
VARIANTS=panodp ITERS=${ITERS:-1050} INIT=0 CFG_SUFFIX=_cpu MINUTES=${MINUTES:-3} bash bench/gpu_train.sh 2>&1 \
  | tee -a $O/log.txt
date -u +%FT%TZ | tee -a $O/date.txt
KEEP="traj_panodp_n512.npz*" bash bench/gpu_pack.sh
