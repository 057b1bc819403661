# Residual PPO on auv_envs/PipelineFollowing-v0 (env kind pipeline_residual, agents/residual.py):
# the action applied is clip(a_analytic + scale * a_learned, -1, 1), a_analytic from the analytic
# law with the current-aware path-following (integral current estimate, crab angle), so PPO only
# learns a bounded correction of it. The learner's observation is the env's, unchanged.
# Keys: train/config.py; env options: auv_envs/tasks/options.py. Units SI.
# Budget: 1M transitions: 276 s on the 2-core CPU machine beside two other trainings (3.6k
# steps/s: the analytic part runs in Python every step).
env:
  kind: pipeline_residual
  options:
    fine_error_scale_m: 0.5   # tanh(s_e / 0.5 m), tanh(y_e / 0.5 m), tanh(psi_e / 0.1 rad) appended
                              # to the observation: centimetre errors become visible (without
                              # them PPO stalled at 3-4x the analytic law's steady error)
    residual:                 # removed from the options before the env is built
      scale: 0.2              # the correction moves each normalised action by at most 0.2
      variant: feedforward    # speed law (single AUV: no followers, same as paper)
      path_variant: current_aware
    pipeline: random          # one of the 5 built-in shapes per episode
    episode_length_s: 200.0
    randomize_start: true
    reward_weights:           # as ppo_pipeline.yaml: a strong speed term pins 1 m/s
      progress: 0.25
      speed: 2.0
    current:                  # domain randomisation: a different current in every episode
      mean_speed_mps: 0.15    # (Gauss-Markov: 0.15 +- 0.1 m/s, any direction)
      speed_std_mps: 0.1
      max_speed_mps: 0.4
      direction_std_rad: 2.0
      time_constant_s: 60.0
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 256              # x 32 envs = 8192 transitions per update
    batch_size: 1024
    n_epochs: 10
    learning_rate: 1.0e-4     # small steps: the analytic part is already good
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.5        # std 0.22 x scale 0.2: first rollouts stay near the analytic law
normalize_reward: true
total_timesteps: 1000000
num_envs: 32
seed: 0
device: cpu
torch_threads: 1
checkpoint_every_steps: 250000
tensorboard: true
eval:
  episodes: 16                # seeds 10000..10015: the same episodes for residual and analytic
  every_steps: 250000
  seed: 10000
  options: {}
