# The no_circular ablation at the paper configuration:
# panodp_5k.yaml with only the variant changed (tests/test_fidelity.py checks it).
name: no_circular_5k
variant: no_circular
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
