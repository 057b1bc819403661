# PPO with parameter sharing on the formation (formation_v0): ONE policy drives both followers
# of every scenario (FormationSB3VecEnv: one SB3 slot per follower, 16 scenarios x 2 followers);
# the leaders fly the analytic law. The lane offsets (d, l0) are in each follower's observation,
# so the shared policy knows which slot it keeps.
# Budget: 6M follower transitions (3M scenario steps): 1170-1192 s on the 2-core machine with
# three other trainings beside it (5.1k steps/s); 9.3k steps/s with one beside it (about 11 min).
env:
  kind: formation_shared
  leader_variant: paper       # the leader's law is the same in both variants
  options:
    reward_weights:           # the env's defaults but failure 100 -> 12000: a collision, grounding
      failure: 12000.0        # or lost vehicle costs more than the per-step terms of a whole
                              # episode flown by the analytic law (up to 5.5k on 120 s from these
                              # starts) and than their discounted sum (gamma 0.99) at -111 per
                              # step, so ending an episode early never pays (docs/learning.md)
    fine_error_scale_m: 0.5   # tanh(s_e / 0.5 m), tanh(y_e / 0.5 m), tanh(psi_e / 0.1 rad) appended
                              # to the observation: centimetre errors become visible (without
                              # them PPO stalled at 3-4x the analytic law's steady error)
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
    learning_rate: 3.0e-4
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
normalize_reward: true
total_timesteps: 6000000      # counted in slot transitions (2 per scenario step)
num_envs: 16                  # scenarios
seed: 0
device: cpu
torch_threads: 1            # 2-3x faster than 2 threads on the 2-core machine (measured)
checkpoint_every_steps: 250000  # checkpoints/model_<steps>.zip (--resume continues)
tensorboard: true           # SB3's logger into OUT/tensorboard (tensorboard --logdir OUT)
eval:
  episodes: 8                 # formation episodes; the return is the followers' mean
  every_steps: 500000
  seed: 10000
  options: {}
