# One device-tool call: the GPU benchmarks of docs/SPEED.md, each step time-boxed, JSON + logs to $OUT.
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O
date -u +%F | tee $O/date.txt
timeout -s INT ${T_STEP:-90} python3 bench/bench_step.py --layout train --worlds 128 --steps 20 --json $O/step_train.json 2>&1 | grep -v warp | tee $O/log.txt
timeout -s INT ${T_BIG:-170} python3 bench/bench_step.py --layout big --agents 512 --steps 20 --json $O/step_big.json 2>&1 | grep -v warp | tee -a $O/log.txt
timeout -s INT ${T_TRAIN:-140} python3 bench/bench_train.py --batch 1024 --horizon 165 --iters 2 --json $O/train_iter.json 2>&1 | grep -v warp | tee -a $O/log.txt
mkdir -p runs/gpu && cp $O/train_iter.json runs/gpu/ 2>/dev/null  # read by gpu_train.sh on the same warm machine
[ -n "$WITH_SENSING" ] && timeout -s INT ${T_SENSE:-60} python3 bench/bench_sensing.py --layout train --k 16,32 --repeats 3 --json $O/sensing_train.json 2>&1 | grep -v warp | tee -a $O/log.txt
true
