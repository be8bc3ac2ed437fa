# One device-tool call (~9.5 min): issue #3 target 6c. Times one iteration of the _fast config, then trains panodp
# and dpd from scratch side by side on the GPU for the same number of iterations (fitted to MINUTES), and bundles
# the run folders (checkpoints, policy/, log.jsonl, curves.png) into $OUT/bundle.tgz.
#   MINUTES=7.5 bash bench/gpu_6c.sh
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O runs/gpu; date -u +%FT%TZ | tee $O/date.txt
XLA_PYTHON_CLIENT_MEM_FRACTION=0.45 timeout -s INT 90 python3 bench/bench_train.py --config panodp_fast --batch 256 \
  --horizon 100 --iters 3 --json $O/train_iter_fast.json 2>&1 | grep -v -i warp | tee $O/log.txt
cp $O/train_iter_fast.json runs/gpu/train_iter.json
INIT=0 CFG_SUFFIX=_fast MAX_ITERS=${MAX_ITERS:-3000} MINUTES=${MINUTES:-7.5} bash bench/gpu_train.sh 2>&1 | tee -a $O/log.txt
date -u +%FT%TZ | tee -a $O/date.txt
bash bench/gpu_pack.sh
