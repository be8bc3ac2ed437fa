# PanoDP, paper defaults (Sec. IV): B = 1024, T = 165, gamma_g = 0.4, AdamW 1e-3 cosine, psi_max = 0.75 rad.
name: panodp
variant: panodp
batch_drones: 1024
drones_per_world: 8
horizon: 165
iters: 50000
lr: 0.001
lr_final: 0.00001
grad_decay: 0.4
grad_clip: 1.0
margin_range: [0.1, 0.3]
scene:
  layout: train
  train_yaw_max_rad: 0.75
