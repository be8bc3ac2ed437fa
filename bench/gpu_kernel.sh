# One device-tool call: the fused depth kernel on the GPU, each step time-boxed, logs and JSON to $OUT (bundled).
# PART=1: its GPU tests, mj_ray parity, sensing speed (JAX caster vs kernel tiles / warps, same card), N = 512.
# PART=2: a training iteration (B = 1024, T = 165) jax vs kernel; N = 512 circle-swap control steps jax vs kernel.
# PART=3: sensing speed and N = 512 / 4096 sensing (kernel defaults vs the JAX caster), N = 512 control steps jax
#         vs kernel, the training iteration with the kernel at 4 / 2 / 1 physics sub-steps and a profiler trace.
source bench/gpu_setup.sh || exit 1
O=${OUT:-/tmp/out}; mkdir -p $O; export PYTHONUNBUFFERED=1
F='Failed to import (mujoco_)?warp|warp-lang|Pallas Triton backend is deprecated|return rule\(ctx'
q() { local t=$1; shift; echo "== $*"; timeout -s INT $t "$@" 2>&1 | grep -v -E "$F" | tee -a $O/log.txt; }
date -u +%FT%T | tee -a $O/log.txt
case "${PART:-1}" in
1)
  q 120 python3 -m pytest -q -p no:cacheprovider tests/test_depth_kernel.py -x
  q 100 python3 bench/bench_kernel.py parity --scenes ${SCENES:-6} --json $O/parity.json
  q 180 python3 bench/bench_kernel.py speed --tiles ${TILES:-16x16,8x16,16x32} --warps ${WARPS:-1,2,4} --json $O/speed.json
  q 90 python3 bench/bench_kernel.py big --drones 512 --obstacles 500 --tiles 16x16,16x32 --warps 1,4 --json $O/big512.json ;;
2)
  for b in kernel jax; do
    q 150 python3 bench/bench_train.py --batch 1024 --horizon 165 --iters 2 --backend $b --json $O/train_$b.json
  done
  for b in kernel jax; do
    q 100 python3 bench/bench_step.py --layout big --agents 512 --steps 20 --backend $b --json $O/step512_$b.json
  done ;;
3)
  q 100 python3 -m pytest -q -p no:cacheprovider tests/test_depth_kernel.py -x
  q 90 python3 bench/bench_kernel.py speed --k 64 --tiles 8x16,16x16,8x8,8x32 --warps 1 --json $O/speed.json
  q 60 python3 bench/bench_kernel.py big --drones 512 --obstacles 500 --tiles 8x16,16x32 --warps 1 --json $O/big512.json
  q 90 python3 bench/bench_kernel.py big --drones 4096 --obstacles 4000 --tiles 8x16,16x32 --warps 1 --repeats 3 --json $O/big4096.json
  for s in 4 2 1; do
    q 100 python3 bench/bench_train.py --batch 1024 --horizon 165 --iters 2 --backend kernel --substeps $s \
      $([ $s = 4 ] && echo "--trace $O/trace") --json $O/train_kernel_s$s.json
  done
  q 60 python3 bench/bench_sensing_parts.py --summarize $O/trace
  for b in kernel jax; do
    q 100 python3 bench/bench_step.py --layout big --agents 512 --steps 20 --backend $b --json $O/step512_$b.json
  done ;;
esac
date -u +%FT%T | tee -a $O/log.txt
bash bench/gpu_pack.sh > /dev/null
