trainer: mappo
env:
  leader_variant: paper
  leader_reward: fleet
  reward_scale: 0.01
  follower_mode: residual
  residual:
    scale: 0.2
    variant: feedforward
    path_variant: paper
    path_gains:
      k2: 2.0208361691871937
      theta_a: 0.753530571362504
      k_delta: 0.7017291622933489
      k3: 0.8480543876633871
    k_v: 2.483464698967558
  options:
    follower_transmit: false
    reward_weights:
      failure: 12000.0
    fine_error_scale_m: 0.5
    pipeline: paper
    episode_length_s: 120.0
    position_noise_m: 5.0
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
algo:
  name: MAPPO
  hyperparameters:
    lr: 0.0001
    gamma: 0.99
    lmbda: 0.95
    clip_epsilon: 0.2
    entropy_coeff: 0.0
    critic_coeff: 1.0
    epochs: 10
    minibatch_size: 1024
    max_grad_norm: 1.0
    normalize_advantage: true
  model:
    actor_cells:
    - 64
    - 64
    critic_cells:
    - 128
    - 128
    activation: tanh
    init_scale: 0.22
    leader_gate_init: 0.5
num_envs: 16
rollout_steps: 128
total_steps: 1000000
seed: 0
torch_threads: 1
max_wall_time_s: 600.0
eval:
  episodes: 8
  every_iterations: 10
  seed: 10000
  test_seed: 50000
  test_episodes: null
  options: {}
layout:
  n_agents: 3
  obs_dim: 34
  act_dim: 3
  n_motion: 2
  leader_dim: 1
  follower_dim: 2
