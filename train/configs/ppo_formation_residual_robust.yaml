# Residual PPO for the followers (as ppo_formation_residual.yaml: one shared correction network,
# each follower flies clip(a_analytic + scale * a_learned, -1, 1)) on the TUNED analytic law
# (baselines/configs/tuned/analytic.yaml: path gains and k_v) and a randomised training
# distribution (docs/environments.md, "Domain randomisation"): every episode starts anywhere
# along the paper pipeline (start_arc_length_m: random; the fleet in its slots with 5 m / 0.5
# rad noise), in a Gauss-Markov current whose mean speed is drawn in 0-0.3 m/s and whose mean
# direction in any direction (0.05 m/s, 0.2 rad about the means: nearly constant over 120 s),
# and the leader makes random inspection stops (on average one per 100 m, 10-60 s at 0.2 m/s,
# the analytic law's v_min) that its last message does not announce. One pipeline: the
# analytic core flies the mission's pipeline. No leader failures (leader_failure_time: [lo, hi]
# would draw one per episode): the correction rides on the analytic law's takeover.
# Budget: 300 s of wall time (max_wall_time_s) on the 2-core machine.
# Measured (docs/learning.md, "Randomised residual followers"): 3 seeds, none better than the
# tuned law, none shipped (those runs drew some starts within the collision distance, which the
# reset now redraws).
env:
  kind: formation_residual
  leader_variant: paper
  options:
    reward_weights:
      failure: 12000.0        # as ppo_formation_residual.yaml: ending early never pays
    fine_error_scale_m: 0.5
    residual:
      scale: 0.2
      variant: feedforward
      path_variant: paper
      k_v: 2.483464698967558  # baselines/configs/tuned/analytic.yaml
      path_gains: {k2: 2.0208361691871937, theta_a: 0.753530571362504,
                   k_delta: 0.7017291622933489, k3: 0.8480543876633871}
    pipeline: paper
    start: {positions_m: null}
    start_arc_length_m: random
    episode_length_s: 120.0
    position_noise_m: 5.0
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
    current: {mean_speed_range_mps: [0.0, 0.3], mean_direction_range_rad: [0.0, 6.2831853],
              speed_std_mps: 0.05, direction_std_rad: 0.2, time_constant_s: 60.0}
    inspection_stops: {per_100m: 1.0, duration_s: [10.0, 60.0], speed_mps: 0.2}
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
total_timesteps: 3000000      # slot transitions; max_wall_time_s stops it first on this machine
max_wall_time_s: 300
num_envs: 16
seed: 0
device: cpu
torch_threads: 1
checkpoint_every_steps: 250000
tensorboard: true
eval:
  episodes: 8
  every_steps: 100000
  seed: 10000
  options: {}
