env:
  kind: leader_gate
  gate:
    objective: information
    formation_weight: 10.0
    bits_weight: 1.0
    max_interval_s: 5.0
    variant: feedforward
  options:
    pipeline: paper
    episode_length_s: 120.0
    position_noise_m: 5.0
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
    channel:
      message_bits: 32
      bandwidth_bps: 32.0
      bucket_capacity_bits: 32.0
    current:
      mean_speed_mps: 0.1
      speed_std_mps: 0.1
      max_speed_mps: 0.4
      direction_std_rad: 2.0
      time_constant_s: 60.0
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 512
    batch_size: 1024
    n_epochs: 10
    learning_rate: 0.0003
    gamma: 0.98
    gae_lambda: 0.95
    ent_coef: 0.01
  policy_kwargs:
    net_arch:
      pi:
      - 32
      - 32
      vf:
      - 64
      - 64
    activation_fn: tanh
total_timesteps: 400000
num_envs: 16
seed: 1
device: cpu
verbose: 0
normalize_reward: true
normalize_observation: false
torch_threads: 1
checkpoint_every_steps: 200000
tensorboard: true
eval:
  episodes: 8
  every_steps: 100000
  seed: 10000
  options: {}
  select: gate_cost
  test_seed: 50000
  test_episodes: 8
