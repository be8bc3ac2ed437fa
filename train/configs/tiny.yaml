# CPU-sized smoke run: B = 8 (one world), T = 20, 4 x 16 x 16 cameras, 24 x 64 panorama.
name: tiny
variant: panodp
batch_drones: 8
drones_per_world: 8
horizon: 20
iters: 30
lr: 0.005
lr_final: 0.0005
max_obstacles: 16
log_every: 1
checkpoint_every: 10
checkpoint_minutes: 1000
sensor:
  width: 16
  height: 16
  max_candidates: 16
pano:
  height: 24
  width: 64
  pool: [2, 2]
