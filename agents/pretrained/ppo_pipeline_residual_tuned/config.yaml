env:
  kind: pipeline_residual
  options:
    fine_error_scale_m: 0.5
    residual:
      scale: 0.2
      variant: feedforward
      path_variant: current_aware
      path_gains:
        k2: 2.0208361691871937
        theta_a: 0.753530571362504
        k_delta: 0.7017291622933489
        k3: 0.8480543876633871
      k_v: 2.483464698967558
    pipeline: random
    episode_length_s: 200.0
    randomize_start: true
    position_noise_m: 10.0
    heading_noise_rad: 1.0
    reward_weights:
      progress: 1.0
      speed: 2.0
      control_effort: 1.0
      heading: 1.0
    current:
      mean_speed_range_mps:
      - 0.0
      - 0.4
      mean_direction_range_rad:
      - 0.0
      - 6.2831853
      speed_std_mps: 0.05
      direction_std_rad: 0.2
      max_speed_mps: 0.4
      time_constant_s: 60.0
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 256
    batch_size: 1024
    n_epochs: 10
    learning_rate: 0.0001
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  policy_kwargs:
    net_arch:
      pi:
      - 64
      - 64
      vf:
      - 64
      - 64
    activation_fn: tanh
    log_std_init: -1.5
total_timesteps: 3000000
num_envs: 32
seed: 2
device: cpu
verbose: 0
normalize_reward: true
normalize_observation: false
torch_threads: 1
checkpoint_every_steps: 500000
tensorboard: true
max_wall_time_s: 300.0
eval:
  episodes: 16
  every_steps: 100000
  seed: 10000
  options: {}
  select: mean_abs_y_e_m
  test_seed: 50000
  test_episodes: 16
