# panodp_cpu with the panorama stitched by the nearest bilinear corner (PanoramaConfig.stitch = min,
# docs/SCENES.md): the thin-obstacle experiment of docs/RESULTS.md ("Bamboo forest"). Otherwise identical to
# panodp_cpu: B = 32 (4 worlds x 8), T = 64, four 32 x 32 cameras -> 48 x 256 panorama -> 12 x 64 policy input.
name: panodp_cpu_min
variant: panodp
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
  width: 32
  height: 32
  max_candidates: 32
pano:
  stitch: min
