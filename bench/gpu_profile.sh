# One short device-tool call (~2 min): where the GPU sensing time goes (docs/SPEED.md, "Reading"). Times the
# parts of sense_depth on the 128 x 8 training layout, mixed and all-sphere obstacles, and saves a profiler trace
# of the K = 64 call; JSON, logs and the trace's kernel summary go to $OUT (the trace itself is bundled).
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O; export PYTHONUNBUFFERED=1
for t in mixed sphere; do
  timeout -s INT 100 python3 bench/bench_sensing_parts.py --types $t --k 1,16,64 --json $O/parts_$t.json \
    $([ $t = mixed ] && echo "--trace $O/trace") 2>&1 | grep -v -i warp | tee $O/parts_$t.log
done
bash bench/gpu_pack.sh
