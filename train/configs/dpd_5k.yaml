# DPD-dagger (one forward ~79 deg 64 x 48 camera instead of the panorama, as dpd.yaml) at the paper configuration:
# panodp_5k.yaml with only the variant changed and the forward sensor (tests/test_fidelity.py checks it).
name: dpd_5k
variant: dpd
batch_drones: 1024
drones_per_world: 8
horizon: 165
iters: 5000
lr: 0.001
lr_final: 0.00001
grad_decay: 0.4
grad_clip: 1.0
log_every: 5
checkpoint_minutes: 2
margin_range: [0.1, 0.3]
# speed (docs/SPEED.md, "The physics layout and the loop, timed"; the same arithmetic up to float rounding;
# dyn.jacobian: sparse, the third option, is the default):
remat: policy
dyn:
  unroll_substeps: true
scene:
  layout: train
  train_yaw_max_rad: 0.75
sensor:
  cam_yaws_deg: [0.0]
  fov_deg: 79.0
  width: 64
  height: 48
