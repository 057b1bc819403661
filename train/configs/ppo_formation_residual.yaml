# Residual PPO for the followers with parameter sharing (env kind formation_residual,
# agents/residual.py): ONE correction network for every follower (FormationSB3VecEnv slots, as
# ppo_formation_shared.yaml); each follower applies clip(a_analytic + scale * a_learned, -1, 1),
# a_analytic from the analytic law (speed law `residual.variant`, path law
# `residual.path_variant`). The leaders fly the analytic law (`leader_variant`, the paper's
# path-following law). The learner's observation is the env's, unchanged.
# Budget: 500k follower transitions: 115 s on the 2-core machine beside two other trainings.
env:
  kind: formation_residual
  leader_variant: paper
  options:
    reward_weights:           # the env's defaults but failure 100 -> 12000: a collision, grounding
      failure: 12000.0        # or lost vehicle costs more than the per-step terms of a whole
                              # episode flown by the analytic law (up to 5.5k on 120 s from these
                              # starts) and than their discounted sum (gamma 0.99) at -111 per
                              # step, so ending an episode early never pays (docs/learning.md)
    fine_error_scale_m: 0.5   # tanh(s_e / 0.5 m), tanh(y_e / 0.5 m), tanh(psi_e / 0.1 rad) appended
                              # to the observation: centimetre errors become visible (without
                              # them PPO stalled at 3-4x the analytic law's steady error)
    residual:                 # removed from the options before the env is built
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
    n_steps: 256              # x 32 slots = 8192 transitions per update
    batch_size: 1024
    n_epochs: 10
    learning_rate: 1.0e-4
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.5
normalize_reward: true
total_timesteps: 500000       # counted in slot transitions (2 per scenario step)
num_envs: 16                  # scenarios
seed: 0
device: cpu
torch_threads: 1
checkpoint_every_steps: 250000
tensorboard: true
eval:
  episodes: 8
  every_steps: 250000
  seed: 10000
  options: {}
