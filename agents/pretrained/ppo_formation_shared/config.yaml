env:
  kind: formation_shared
  mirror_lanes: true
  leader_variant: paper
  options:
    follower_transmit: true
    fine_error_scale_m: 0.5
    pipeline: paper
    episode_length_s: 300.0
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
    learning_rate: lin_3e-4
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
    log_std_init: -1.0
total_timesteps: 6000000
num_envs: 16
seed: 2
device: cpu
verbose: 0
normalize_reward: true
normalize_observation: false
torch_threads: 1
checkpoint_every_steps: 250000
tensorboard: true
eval:
  episodes: 8
  every_steps: 500000
  seed: 10000
  options: {}
  select: mean_abs_delta_s_m
  test_seed: 50000
  test_episodes: 8
