env:
  kind: formation_residual
  leader_variant: paper
  options:
    fine_error_scale_m: 0.5
    residual:
      scale: 0.2
      variant: feedforward
      path_variant: paper
    pipeline: paper
    episode_length_s: 120.0
    position_noise_m: 5.0
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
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
total_timesteps: 500000
num_envs: 16
seed: 1
device: cpu
verbose: 0
normalize_reward: true
normalize_observation: false
torch_threads: 1
checkpoint_every_steps: 250000
tensorboard: true
eval:
  episodes: 8
  every_steps: 250000
  seed: 10000
  options: {}
  select: mean_abs_delta_s_m
  test_seed: 50000
  test_episodes: 8
