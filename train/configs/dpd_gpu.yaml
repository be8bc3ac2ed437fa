# The one-GPU run of the shipped dpd policy (docs/TRAINING.md): the paper configuration (dpd.yaml: B = 1024,
# T = 165, gamma_g = 0.4, AdamW 1e-3 cosine) with the cosine schedule over the iterations that one device-tool call
# affords, warm-started from the CPU-trained policy (`--init assets/policies/cpu_1050/dpd`; bash bench/gpu.sh train).
name: dpd_gpu
variant: dpd
batch_drones: 1024
drones_per_world: 8
horizon: 165
iters: 300
lr: 0.001
lr_final: 0.00001
grad_decay: 0.4
grad_clip: 1.0
log_every: 5
checkpoint_minutes: 3
margin_range: [0.1, 0.3]
scene:
  layout: train
  train_yaw_max_rad: 0.75
sensor:
  cam_yaws_deg: [0.0]
  fov_deg: 79.0
  width: 64
  height: 48
