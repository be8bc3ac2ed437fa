# One device-tool call: the stress sweep (eval/stress.py), one process per method in parallel on one GPU, resumed
# from eval/results/stress (copied in first), results -> $OUT/stress. Optional N = 512 render trajectory first;
# GPU_POLICIES=1 evaluates the policies gpu_train.sh left on this warm machine. Everything is bundled ($OUT/bundle.tgz).
#   T=500 RENDER=1 GPU_POLICIES=1 METHODS=dcbf,apf,... CONFIGS=N512_rho1_vrand,... bash bench/gpu_stress.sh
# FRESH=1 starts from no run files (to time the whole sweep on the GPU); sweep_wall.txt records the wall time.
# SWEEP_DIR=runs/sweep_gpu keeps the sweep on the warm machine (runs/ is ignored, so it survives between calls):
# a second call with the same SWEEP_DIR resumes it, and sweep_wall.txt there gets one line per call (sum = wall).
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; D=${SWEEP_DIR:-$O/stress}; mkdir -p $O/stress
export PYTHONUNBUFFERED=1
if [ ! -d $D/runs ]; then mkdir -p $D; [ "${FRESH:-0}" = 1 ] || cp -r eval/results/stress/. $D/ 2>/dev/null; fi
if [ "${RENDER:-0}" = 1 ]; then
  bash bench/gpu_render_sim.sh
fi
M=${METHODS:-panodp,dpd,dcbf,ramft,cbfaf,hilcbf,dwa,apf,orca,goal}
t0=$(date +%s); ls $D/runs/*.json 2>/dev/null | wc -l > $O/stress_runs_before.txt
n=$(echo $M | tr ',' '\n' | wc -l)
for k in $(seq 0 $((n - 1))); do
  timeout -s INT ${T:-480} python3 -m eval.stress stress --out $D --methods $M --shard $k/$n --quiet ${CONFIGS:+--configs $CONFIGS} \
    > $O/stress_shard$k.log 2>&1 &
done
wait
echo "sweep wall $(( $(date +%s) - t0 )) s for methods $M, ${CONFIGS:-all} configs, $(cat $O/stress_runs_before.txt) run files before," \
  "$(ls $D/runs/*.json | wc -l) after ($(nvidia-smi --query-gpu=name --format=csv,noheader), $(date -u +%F))" | tee -a $D/sweep_wall.txt
python3 -m eval.stress stress --out $D --methods $M --tables-only 2>&1 | grep -v -i warp | tail -3
[ "$D" = "$O/stress" ] || cp -r $D/. $O/stress/
grep -h "SR\|FAILED" $O/stress_shard*.log | grep -v -i warp | tail -40
KEEP="traj_panodp_n512.npz*" bash bench/gpu_pack.sh  # the device tool returns at most 8 files: one bundle
