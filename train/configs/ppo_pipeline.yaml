# PPO on auv_envs/PipelineFollowing-v0: one AUV follows a pipeline 5 m above it at 1 m/s.
# Keys: train/config.py; env options: auv_envs/tasks/options.py. Units SI.
# Budget: 3M transitions: 267-297 s on the 2-core CPU machine with another training beside it
# (11.3k steps/s), 517 s with three beside it; best model at 2.75-3M steps (3 seeds).
env:
  kind: pipeline
  options:
    fine_error_scale_m: 0.5   # tanh(s_e / 0.5 m), tanh(y_e / 0.5 m), tanh(psi_e / 0.1 rad) appended
                              # to the observation: centimetre errors become visible (without
                              # them PPO stalled at 3-4x the analytic law's steady error)
    pipeline: random          # one of the 5 built-in shapes per episode: generalise across them
    episode_length_s: 200.0   # the env's default (paper: 300 s); long enough to see the whole
                              # arc-length range of the benchmark's missions
    randomize_start: true     # start noise on (default: +-5 m, +-0.5 rad, 0.5 +- 0.3 m/s) ...
    position_noise_m: 8.0     # ... wider in position: also learn to re-acquire the lane
    reward_weights:           # the env's defaults but progress 0.5 -> 0.25 and speed 0.5 -> 2:
      progress: 0.25          # before progress was capped at the mission speed, PPO flew at
      speed: 2.0              # ~2 m/s with the defaults and ~1.6 m/s with progress 0.25 alone
                              # (closing y_e faster pays); a strong speed term pins 1 m/s
    current:                  # domain randomisation: a different current in every episode
      mean_speed_mps: 0.1     # (Gauss-Markov, stationary draw at reset: 0.1 +- 0.1 m/s,
      speed_std_mps: 0.1      #  any direction, slowly varying over a minute)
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
    learning_rate: 3.0e-4
    gamma: 0.99               # horizon ~100 steps = 10 s, the time scale of re-acquiring a lane
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0             # the Gaussian's own log-std decays; no entropy bonus needed
    vf_coef: 0.5
    max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0        # std 0.37 in the [-1, 1] action box: calm first rollouts
normalize_reward: true        # returns span -3e4 (lost early) .. +1e2: without scaling the value
                              # function lags and PPO learns several times slower (measured)
total_timesteps: 3000000
num_envs: 32
seed: 0
device: cpu
torch_threads: 1            # 2-3x faster than 2 threads on the 2-core machine (measured)
checkpoint_every_steps: 500000  # checkpoints/model_<steps>.zip (--resume continues)
tensorboard: true           # SB3's logger into OUT/tensorboard (tensorboard --logdir OUT)
eval:
  episodes: 16                # seeds 10000..10015: the same episodes for PPO and the analytic law
  every_steps: 250000
  seed: 10000
  options: {}
