# MAPPO (TorchRL) on the formation: the leader's transmit gate and ONE follower policy shared by
# both followers trained together, with centralised critics over the whole fleet's observations.
# The leader's motion flies the analytic law; the followers' transmit gates are masked.
# python -m train.train_mappo --config train/configs/mappo_formation.yaml --out runs/mappo
trainer: mappo
env:
  leader_variant: paper       # the leader's motion law
  leader_reward: fleet        # the leader learns on the fleet's mean reward (own: its own only)
  reward_scale: 0.01          # per-step rewards reach -50: keep value targets near 1
  options:
    reward_weights:           # as ppo_formation_shared: ending an episode early never pays
      failure: 12000.0
    fine_error_scale_m: 0.5   # centimetre errors visible to the followers
    follower_transmit: false  # the followers' gates masked: only the leader speaks
    pipeline: paper
    episode_length_s: 120.0
    position_noise_m: 5.0
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
algo:
  name: MAPPO
  hyperparameters:
    lr: 3.0e-4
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
    actor_cells: [64, 64]
    critic_cells: [128, 128]
    activation: tanh
    init_scale: 0.37          # the actors' initial action noise (as SB3's log_std_init -1)
num_envs: 16                  # scenarios stepped together (one batched simulator)
rollout_steps: 128            # x 16 scenarios = 2048 fleet steps per iteration
total_steps: 1000000          # scenario (fleet) steps
seed: 0
torch_threads: 1
eval:
  episodes: 8                 # validation episodes (seeds 10000 + i): picks best_policy.pt
  every_iterations: 10
  seed: 10000
  test_seed: 50000            # held-out test episodes of eval.json
  test_episodes: null         # null: as many as eval.episodes
  options: {}
