# Residual PPO on auv_envs/PipelineFollowing-v0, kinematic model (env kind pipeline_residual,
# agents/residual.py): the tuned current-aware analytic law (integral current estimate, crab
# angle; baselines/configs/tuned/analytic.yaml's gains) plus a learned correction of at most
# 0.2 per normalised action, trained over a randomised distribution: the built-in pipelines,
# starts up to 10 m / 1 rad off the track, and a Gauss-Markov current whose mean speed is drawn
# per episode in 0-0.4 m/s (0.4 x the mission speed, the env's bound) in any direction.
# The same recipe as ppo_pipeline_dynamic_residual.yaml on the kinematic vehicle.
# Keys: train/config.py; env options: auv_envs/tasks/options.py. Units SI.
# Budget: 5 minutes of wall time per seed on the 2-core CPU machine (max_wall_time_s).
env:
  kind: pipeline_residual
  options:
    fine_error_scale_m: 0.5
    residual:
      scale: 0.2
      variant: feedforward
      path_variant: current_aware
      path_gains: {k2: 2.0208361691871937, theta_a: 0.753530571362504,
                   k_delta: 0.7017291622933489, k3: 0.8480543876633871}
      k_v: 2.483464698967558
    pipeline: random
    episode_length_s: 200.0
    randomize_start: true
    position_noise_m: 10.0
    heading_noise_rad: 1.0
    reward_weights:           # effort and progress priced: no crabbing, no thrust burnt
      progress: 1.0
      speed: 2.0
      control_effort: 1.0
      heading: 1.0
    current: {mean_speed_range_mps: [0.0, 0.4], mean_direction_range_rad: [0.0, 6.2831853],
              speed_std_mps: 0.05, direction_std_rad: 0.2, max_speed_mps: 0.4,
              time_constant_s: 60.0}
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
total_timesteps: 3000000
max_wall_time_s: 300
num_envs: 32
seed: 0
device: cpu
torch_threads: 1
checkpoint_every_steps: 500000
tensorboard: true
eval:
  episodes: 16                # validation 10000..10015, test 50000..50015
  every_steps: 100000
  seed: 10000
  options: {}
