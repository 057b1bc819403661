# PPO on auv_envs/PipelineFollowing-v0 with vehicle_model="dynamic": one fully actuated AUV whose
# actions are the surge and sway forces and the yaw moment (normalised to [-1, 1]), following a
# pipeline 5 m above it at 1 m/s. Warm start: behaviour cloning from the tuned analytic law
# flying through the vehicle's inner loop (pretrain:, train/pretrain.py), then PPO.
# Keys: train/config.py; env options: auv_envs/tasks/options.py. Units SI.
# Budget: 5 minutes of wall time per seed on the 2-core CPU machine with other work beside it
# (max_wall_time_s; results in docs/learning.md).
env:
  kind: pipeline
  options:
    vehicle_model: dynamic    # forces and moment (actuation: full, 3 commands)
    fine_error_scale_m: 0.5   # tanh(s_e / 0.5 m), tanh(y_e / 0.5 m), tanh(psi_e / 0.1 rad) appended
    pipeline: random          # one of the 5 built-in shapes per episode
    episode_length_s: 200.0
    randomize_start: true
    position_noise_m: 8.0
    reward_weights:           # the env's defaults, but effort and progress priced: with the
      progress: 1.0           # kinematic config's weights (effort 0.05, progress 0.25) PPO held
      speed: 2.0              # the sway thruster at its limit and crabbed (mean squared action
      control_effort: 1.0     # 0.98 against the law's 0.075) and lost progress
      heading: 1.0
    current: {mean_speed_mps: 0.1, speed_std_mps: 0.1, max_speed_mps: 0.4,
              direction_std_rad: 2.0, time_constant_s: 60.0}
pretrain:
  gains: tuned                # baselines/configs/tuned/analytic.yaml
  variant: feedforward
  steps: 200000               # expert transitions (6250 steps of 32 envs)
  epochs: 15
  log_std: -2.0               # std 0.14: PPO's first rollouts stay near the cloned law
  dagger_rounds: 1            # then the cloned policy flies 50k transitions, the law labels them
  dagger_steps: 50000
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 256              # x 32 envs = 8192 transitions per update
    batch_size: 1024
    n_epochs: 10
    learning_rate: 1.0e-4     # small steps: the cloned law is already good
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
normalize_reward: true
total_timesteps: 3000000
max_wall_time_s: 300          # whichever comes first
num_envs: 32
seed: 0
device: cpu
torch_threads: 1
checkpoint_every_steps: 500000
tensorboard: true
eval:
  episodes: 16                # seeds 10000..10015: validation; test: 50000..50015
  every_steps: 250000
  seed: 10000
  options: {}
