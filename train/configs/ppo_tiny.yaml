# CPU-sized Brax PPO smoke run (tests/test_ppo.py, docs/TRAINING.md "PPO (Brax)"): 2 worlds of N = 2 drones,
# 4 x 8 x 8 cameras -> 12 x 32 panorama, a small PanoDP network, 320 env steps (8 PPO iterations of 40 env
# steps, logged after 4 and 8). No Brax evaluator (its compilation would double the run's time on a CPU): the
# logged episode metrics are the training episodes'.
algo: ppo
name: ppo_tiny
env: train_worlds
train_worlds:
  drones_per_world: 2
  max_obstacles: 8
  horizon: 20
  scene:
    layout: train
    train_group_size: [2, 2]
  sensor:
    width: 8
    height: 8
    max_candidates: 8
  pano:
    height: 12
    width: 32
    pool: [1, 1]
hidden: 32
conv_channels: [8, 16, 16]
value_hidden: [32]
init_noise_std: 0.5
num_timesteps: 320
num_envs: 2
unroll_length: 10
batch_size: 2
num_minibatches: 2
num_updates_per_batch: 2
learning_rate: 0.003
num_evals: 3
run_evals: false
num_eval_envs: 2
seed: 0
