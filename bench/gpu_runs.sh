# One device-tool call: train several runs side by side on one GPU, each started or resumed, and bring them back.
#   RUNS="name config [--set KEY=VALUE ...]; name2 config2 ..." MINUTES=M [STOP_AT=J] bash bench/gpu_runs.sh
# Run folders live in runs/paper/<name>. A folder that already holds a checkpoint (carried in from an earlier call:
# carry "runs/paper") is resumed with `panodp train --resume`; otherwise a new run starts from `config` with the
# given --set overrides (the run's config.yaml records them, so a resume needs none). Each run stops after MINUTES
# wall minutes or at STOP_AT total iterations (default: the config's `iters`, the cosine schedule's length).
# Every run folder comes back as $OUT/<name>.tgz (newest checkpoint only) with the logs; at most 7 runs per call.
source ${SETUP:-bench/gpu_setup.sh} || exit 1  # SETUP=/dev/null: a local dry run in the .venv
O=${OUT:-/tmp/out}; mkdir -p $O runs/paper
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_MEM_FRACTION=${MEM_FRACTION:-0.15}
M=${MINUTES:-8}; names=()
IFS=';' read -ra entries <<< "$RUNS"
for e in "${entries[@]}"; do
  read -ra w <<< "$e"; [ ${#w[@]} -ge 2 ] || continue
  name=${w[0]}; cfg=${w[1]}; dir=runs/paper/$name; names+=("$name")
  stop=""; [ -n "$STOP_AT" ] && stop="--iters $STOP_AT"
  if ls -d $dir/ckpt_* > /dev/null 2>&1; then
    args="--resume $dir"
  else
    args="--config $cfg --out $dir ${w[*]:2}"
  fi
  echo "[$name] panodp train $args $stop --minutes $M" | tee -a $O/plan.txt
  python3 -m panodp_mjx.cli train $args $stop --minutes $M --no-tensorboard > $O/$name.log 2>&1 &
done
wait
nvidia-smi --query-gpu=name --format=csv,noheader >> $O/plan.txt
for name in "${names[@]}"; do
  dir=runs/paper/$name
  newest=$(ls -d $dir/ckpt_* 2>/dev/null | sort -t_ -k2 -n | tail -1)
  for c in $(ls -d $dir/ckpt_* 2>/dev/null); do [ "$c" = "$newest" ] || rm -rf "$c"; done
  grep -v -i warp $O/$name.log | tr '\r' '\n' | grep -v "it/s\]$" > $dir/train.log
  tar czf $O/$name.tgz -C runs/paper $name && rm $O/$name.log
  echo "== $name: $(ls $dir | tr '\n' ' ')"; tail -3 $dir/train.log
done
ls -la $O
