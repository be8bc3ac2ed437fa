# Brax PPO on the paper's training worlds for one GPU, sized (by estimate, not yet measured: no GPU time this
# session) for about 20 minutes: 256 worlds x 8 drones = 2048 drones per env step, 4 x 64 x 64 cameras, the
# 12 x 64 panorama and the panodp encoder widths of the BPTT runs (panodp_gpu.yaml), T = 165 steps per episode.
# Compare with BPTT at equal wall time: `panodp train --algo ppo --config ppo --minutes 20` and
# `panodp train --config panodp_gpu --minutes 20` (docs/TRAINING.md, "PPO (Brax)").
algo: ppo
name: ppo
env: train_worlds
train_worlds:
  drones_per_world: 8
  max_obstacles: 48
  horizon: 165
  margin_range: [0.1, 0.3]
  scene:
    layout: train
    train_yaw_max_rad: 0.75
  pano:
    stitch: min
hidden: 192
conv_channels: [32, 64, 128]
value_hidden: [256, 256]
init_noise_std: 0.5
num_timesteps: 10000000
num_envs: 256
unroll_length: 16
batch_size: 256
num_minibatches: 8
num_updates_per_batch: 4
learning_rate: 0.0003
entropy_cost: 0.001
discounting: 0.97
gae_lambda: 0.95
clipping_epsilon: 0.2
reward_scaling: 0.1
max_grad_norm: 1.0
num_evals: 20
num_eval_envs: 64
seed: 0
