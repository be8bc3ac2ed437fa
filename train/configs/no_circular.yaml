# Ablation no_circular (paper Table I): PanoDP training with one component changed.
name: no_circular
variant: no_circular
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
