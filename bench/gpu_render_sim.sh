# Part of a device-tool call (after `source bench/gpu_setup.sh`): simulates the N = 512 circle-swap video of
# docs/SPEED.md (the CPU video's exact command) with --save-trajectory into $OUT; render it locally with
# `panodp render ... --trajectory`. The device tool returns files up to 16 MiB, so a larger trajectory is split
# into 15 MB parts (`cat traj_panodp_n512.npz.part* > traj.npz` here). Time box: T_RENDER seconds (default 150).
O=${OUT:-/tmp/out}; mkdir -p $O
/usr/bin/time -f "render-sim wall %e s" timeout -s INT ${T_RENDER:-150} python3 -m panodp_mjx.cli render \
  --layout circle-swap --agents 512 --density 1 --seed 0 --controller panodp --camera-width 32 --speed 2 \
  --speedup 10 --pano-every 5 --save-trajectory $O/traj_panodp_n512.npz 2>&1 \
  | grep -v -i warp | tr '\r' '\n' | tail -4 | tee $O/render_sim.log
f=$O/traj_panodp_n512.npz
[ -f $f ] && [ $(stat -c%s $f) -gt 15000000 ] && split -b 15000000 -d $f $f.part && rm $f
ls -la $O/traj_panodp_n512.npz* 2>/dev/null
true
