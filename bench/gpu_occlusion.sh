# One device-tool call: the paper-sized camera-failure / veer study (eval/occlusion.py: 10 seeds x 1024 drones,
# T = 165), one process per method on one GPU, resumable (run files present are skipped), bundled ($OUT/bundle.tgz).
#   T=480 METHODS=panodp,dpd,orca,dcbf,hilcbf,goal GPU_POLICIES=1 bash bench/gpu_occlusion.sh
# GPU_POLICIES=1 uses the policies bench/gpu_train.sh left on this warm machine (else the shipped ones).
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O/occlusion
export PYTHONUNBUFFERED=1
cp -r eval/results/occlusion/. $O/occlusion/ 2>/dev/null
M=${METHODS:-panodp,dpd,orca,dcbf,hilcbf,goal}
study="--seeds ${SEEDS:-10} --drones ${DRONES:-1024} --horizon 165 --out $O/occlusion --quiet"
t0=$(date +%s)
for m in $(echo $M | tr ',' ' '); do
  timeout -s INT ${T:-480} python3 -m eval.stress occlusion --methods $m $study > $O/occlusion_$m.log 2>&1 &
done
wait
# the per-method processes each wrote the summary of their own method; one pass over the run files (no compute) rewrites it
python3 -m eval.stress occlusion --tables-only --methods $M $study > $O/occlusion_summary.log 2>&1
echo "occlusion wall $(( $(date +%s) - t0 )) s ($(nvidia-smi --query-gpu=name --format=csv,noheader), $(date -u +%F))" \
  | tee $O/occlusion_wall.txt
grep -v -i warp $O/occlusion_summary.log | tail -30
bash bench/gpu_pack.sh
