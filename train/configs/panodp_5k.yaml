# PanoDP at the paper's configuration (panodp.yaml: B = 1024, T = 165, four 64 x 64 cameras, gamma_g = 0.4, AdamW
# 1e-3 cosine, psi_max = 0.75 rad) with the cosine schedule over 5 000 iterations instead of the paper's 50 000,
# the length fixed in advance so that chunks of < 10 GPU-minutes resumed with `panodp train --resume` compose into
# one run (bash bench/gpu.sh train; docs/TRAINING.md "Paper-size runs").
name: panodp_5k
variant: panodp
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
