# MAPPO (TorchRL) on the formation with RESIDUAL followers: the leader's transmit gate and ONE
# follower correction network shared by both followers trained together (centralised critics
# over the whole fleet's observations). Each follower flies clip(a_analytic + scale * a_learned,
# -1, 1) (agents/residual.py, as train/configs/ppo_formation_residual.yaml), a_analytic the
# feed-forward law with the tuned gains of baselines/configs/tuned/analytic.yaml from the same
# observation; the correction network's output layer starts at zero and the leader's gate at
# "transmit", so training starts at the tuned law. The leader's motion flies the analytic law; the followers' transmit gates are masked.
# Budget: max_wall_time_s 600 s on the 2-core machine (docs/learning.md).
# python -m train.train_mappo --config train/configs/mappo_formation_residual.yaml --out runs/mappo_res
trainer: mappo
env:
  leader_variant: paper       # the leader's motion law
  leader_reward: fleet        # the leader learns on the fleet's mean reward (own: its own only)
  reward_scale: 0.01          # per-step rewards reach -50: keep value targets near 1
  follower_mode: residual     # the follower actor's output corrects the analytic law's action
  residual:
    scale: 0.2                # the correction moves each normalised component by at most 0.2
    variant: feedforward
    path_variant: paper
    k_v: 2.483464698967558    # baselines/configs/tuned/analytic.yaml
    path_gains: {k2: 2.0208361691871937, theta_a: 0.753530571362504,
                 k_delta: 0.7017291622933489, k3: 0.8480543876633871}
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
    lr: 1.0e-4                # as ppo_formation_residual: small steps around the tuned law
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
    init_scale: 0.22          # the actors' initial action noise (as SB3's log_std_init -1.5)
    leader_gate_init: 0.5     # the gate starts at +0.5 for every observation: the leader
                              # transmits at every step, as the analytic law (the noise 0.22
                              # around atanh(0.5) = 0.55 rarely crosses 0)
num_envs: 16                  # scenarios stepped together (one batched simulator)
rollout_steps: 128            # x 16 scenarios = 2048 fleet steps per iteration
total_steps: 1000000          # scenario (fleet) steps
max_wall_time_s: 600          # stop after the iteration that passes 600 s
seed: 0
torch_threads: 1
eval:
  episodes: 8                 # validation episodes (seeds 10000 + i): picks best_policy.pt
  every_iterations: 10
  seed: 10000
  test_seed: 50000            # held-out test episodes of eval.json
  test_episodes: null         # null: as many as eval.episodes
  options: {}
