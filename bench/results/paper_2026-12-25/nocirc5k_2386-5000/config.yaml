name: no_circular_5k
variant: no_circular
batch_drones: 1024
drones_per_world: 8
horizon: 165
iters: 5000
lr: 0.001
lr_final: 1.0e-05
weight_decay: 0.0001
grad_clip: 1.0
grad_decay: 0.4
grad_decay_per_second: true
margin_range:
- 0.1
- 0.3
max_obstacles: 48
seed: 0
dpd_layout: reference
conv_dtype: float32
remat: policy
checkpoint_every: 100
checkpoint_minutes: 2.0
log_every: 5
scene:
  layout: train
  n_agents: 64
  density: 1.0
  density_area_m2: 20.0
  spacing_m: 2.0
  min_ring_radius_m: 15.0
  layer_height_m: 2.0
  layer_gap_m: 1.5
  clear_radius_m: 2.0
  obstacle_radius_m:
  - 0.4
  - 1.2
  dynamic_fraction: 0.0
  yaw_rad: 0.0
  drone_radius_m: 0.15
  seed: 0
  ring_radius_per_sqrt_agent_m: 2.55
  train_group_size:
  - 4
  - 8
  train_side_distance_m:
  - 10.0
  - 20.0
  train_drone_gap_m:
  - 1.0
  - 2.0
  train_altitude_m:
  - 1.0
  - 3.0
  train_density:
  - 0.5
  - 2.5
  train_clear_radius_m: 1.0
  train_yaw_max_rad: 0.75
  bamboo:
    pattern: swap
    forest_length_m: 14.0
    forest_width_m: 16.0
    entry_gap_m: 3.0
    max_line_width_m: 24.0
    stalks_per_m2: 0.6
    stalk_diameter_m:
    - 0.03
    - 0.07
    stalk_height_m:
    - 4.0
    - 9.0
    lean_max_deg: 8.0
    segment_length_m: 1.0
    leaves_per_stalk: 4
    leaf_half_size_m:
    - 0.12
    - 0.02
    - 0.002
    leaf_min_height_frac: 0.6
    clear_radius_m: 2.0
    wind:
      mean_mps:
      - 0.5
      - 0.0
      - 0.0
      std_mps:
      - 0.8
      - 0.8
      - 0.2
      corr_length_m: 3.0
      corr_time_s: 2.0
      n_modes: 64
      gust_rate_hz: 0.1
      gust_amplitude_mps:
      - 1.5
      - 3.0
      gust_duration_s: 2.0
      gust_radius_m: 5.0
      horizon_s: 300.0
sensor:
  cam_yaws_deg:
  - 0.0
  - 90.0
  - 180.0
  - 270.0
  fov_deg: 100.0
  width: 64
  height: 64
  d_max_m: 24.0
  geomgroup:
  - 1
  - 1
  - 0
  - 0
  - 0
  - 0
  max_candidates: 64
  drone_chunk: 0
  cull_tile_px: 16
  candidate_block: 8
  backend: auto
  kernel_candidates: 512
pano:
  height: 48
  width: 256
  vfov_deg: 80.0
  d_min_m: 0.3
  d_max_m: 24.0
  beta: 3.0
  gamma: 0.6
  noise_std: 0.02
  pool:
  - 4
  - 4
  failed_depth_m: 100.0
  stitch: bilinear
dyn:
  ctrl_hz: 15.0
  n_substeps: 4
  mass_kg: 1.0
  lag_rate:
  - 10.8
  - 13.2
  drag:
  - 0.3
  - 0.45
  wind_std_mps:
  - 1.0
  - 1.0
  - 0.2
  disturbance_std_mps2: 0.1
  max_accel_mps2: 8.0
  max_speed_mps:
  - 0.75
  - 3.25
  yaw_rate_radps: 3.0
  gravity_mps2: 9.81
  randomize: true
  jacobian: sparse
  implicit_damping: true
  unroll_substeps: true
loss:
  w_v: 1.0
  w_v_hat: 2.0
  w_col: 5.0
  w_obj: 2.0
  w_acc: 0.01
  w_jrk: 0.001
  kappa: 32.0
  smooth_l1_beta: 1.0
  avg_window: 30
