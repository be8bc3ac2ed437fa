# A 20-minute GPU run (panodp; target: SR >= 80 % on circle-swap N = 64 within 20 min of one H100): the paper's
# loss, gradient decay, optimiser and full
# sensing (4 x 64 x 64 cameras for panodp, one 79 deg camera for dpd), but B = 256 drones (32 worlds x 8) and
# T = 100 control steps (6.7 s) per iteration, so that one H100 affords ~4x more gradient steps in the same wall
# time than B = 1024, T = 165 (docs/TRAINING.md). From scratch: bench/gpu.sh train (bench/README.md)
name: panodp_fast
variant: panodp
batch_drones: 256
drones_per_world: 8
horizon: 100
iters: 300
lr: 0.001
lr_final: 0.00001
grad_decay: 0.4
grad_clip: 1.0
log_every: 5
checkpoint_minutes: 3
margin_range: [0.1, 0.3]
pano:
  stitch: min
scene:
  layout: train
  train_yaw_max_rad: 0.75
