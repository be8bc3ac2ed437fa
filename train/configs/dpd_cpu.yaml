# Reduced DPD-dagger run, same budget as panodp_cpu: one forward 79 deg camera at 32 x 24, pooled 2 x 2 -> the same
# 12 x 16 input as the full DPD config.
name: dpd_cpu
variant: dpd
batch_drones: 32
drones_per_world: 8
horizon: 64
iters: 20000
lr: 0.001
lr_final: 0.00001
grad_decay: 0.4
grad_clip: 1.0
max_obstacles: 32
log_every: 5
checkpoint_minutes: 5
sensor:
  cam_yaws_deg: [0.0]
  fov_deg: 79.0
  width: 32
  height: 24
  max_candidates: 32
pano:
  pool: [2, 2]
