# ppo_formation_residual_mix.yaml with the coordinated vehicle's observation (observed_senders:
# lead): the shared part holds the message block of the vehicle each follower coordinates with
# by the takeover rule (the leader, or after a leader failure the lowest-numbered vehicle still
# heard), its index, the follower's lane relative to it and a flag for leading itself; the same
# size for every fleet, so one shared residual network flies them all. The mixture, as the mix
# config: fleets of 2, 4 and 6 followers, the paper's link and the nanomodem, and a leader that
# stops (fails) at a time drawn per episode in 50-110 s, side by side in one SB3 VecEnv.
# Everything else as the fleet config: pipelines, starts anywhere along them with 1.5 m /
# 0.3 rad noise, Gauss-Markov currents of mean 0-0.3 m/s in any direction, random inspection
# stops.
# Budget: max_wall_time_s 600 s on the 2-core machine.
env:
  kind: formation_residual
  leader_variant: paper
  options:
    observed_senders: lead
    reward_weights:
      failure: 20000.0        # above a whole 6-follower episode (up to 12128 for the analytic
                              # law, tests/test_collision_cost.py): ending early never pays
    fine_error_scale_m: 0.5
    residual:
      scale: 0.2
      variant: feedforward
      path_variant: paper
      k_v: 2.483464698967558  # baselines/configs/tuned/analytic.yaml
      path_gains: {k2: 2.0208361691871937, theta_a: 0.753530571362504,
                   k_delta: 0.7017291622933489, k3: 0.8480543876633871}
    pipelines: [paper, random_curvature]
    start: {positions_m: null}
    start_arc_length_m: random
    episode_length_s: 120.0
    position_noise_m: 1.5
    heading_noise_rad: 0.3
    speed_noise_mps: 0.1
    current: {mean_speed_range_mps: [0.0, 0.3], mean_direction_range_rad: [0.0, 6.2831853],
              speed_std_mps: 0.05, direction_std_rad: 0.2, time_constant_s: 60.0}
    inspection_stops: {per_100m: 1.0, duration_s: [10.0, 60.0], speed_mps: 0.2}
  mixture:                    # shares of num_envs (scenarios); slots = scenarios x followers
    - {share: 2, options: {n_followers: 2}}
    - {share: 1, options: {n_followers: 4}}
    - {share: 1, options: {n_followers: 6}}
    - {share: 1, options: {n_followers: 2, channel: nanomodem}}
    - {share: 1, options: {n_followers: 2, leader_failure_time: [50.0, 110.0],
                           leader_failure_mode: stop}}
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 192              # x 36 slots (12 scenarios: 4x2 + 2x4 + 2x6 + 2x2 + 2x2) = 6912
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
max_wall_time_s: 600
num_envs: 12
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
