# One device-tool call (~7 min): the GPU benchmarks of docs/SPEED.md (bench/gpu_bench.sh with sensing).
# PROBES=1 adds one N = 512 circle-swap episode of dcbf and of panodp (episode wall time).
export PYTHONUNBUFFERED=1 WITH_SENSING=${WITH_SENSING-1} T_STEP=${T_STEP:-80} T_BIG=${T_BIG:-170} T_TRAIN=${T_TRAIN:-150}
bash bench/gpu_bench.sh
[ "${PROBES:-0}" = 1 ] || exit 0
source bench/gpu_setup.sh >/dev/null
for c in dcbf panodp; do
  /usr/bin/time -f "eval512 $c wall %e s" timeout -s INT 80 python3 -m panodp_mjx.cli eval --controller $c --agents 512 --density 1 --maps 1 --seed 0 --json $OUT/eval512_$c.json --quiet 2>&1 | grep -v -i warp | tail -8 | tee -a $OUT/log.txt
done
