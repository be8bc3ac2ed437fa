export PYTHONUNBUFFERED=1 WITH_SENSING=1 T_STEP=90 T_BIG=100 T_TRAIN=150
bash bench/gpu_bench.sh
source bench/gpu_setup.sh >/dev/null
for c in dcbf panodp; do
  /usr/bin/time -f "eval512 $c wall %e s" timeout -s INT 80 python3 -m panodp_mjx.cli eval --controller $c --agents 512 --density 1 --maps 1 --seed 0 --json $OUT/eval512_$c.json --quiet 2>&1 | grep -v -i warp | tail -8 | tee -a $OUT/log.txt
done
