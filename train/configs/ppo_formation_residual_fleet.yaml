# Residual PPO for the followers of a fleet of any size (as ppo_formation_residual_robust.yaml:
# one shared correction network on the TUNED analytic law, each follower flies
# clip(a_analytic + scale * a_learned, -1, 1)), on an observation whose size does not depend on
# the fleet: observed_senders: leader (auv_envs/tasks/observations.py): a follower observes its
# own part, the leader's message block (value, age, never received) and its own lane (d, l0),
# nothing of the other followers. With the followers' gates masked (the kind's default) a
# follower's episode then depends on the fleet only through its lane and its neighbours, so the
# six-follower fleet trained on here (lanes +-7, +-14, +-21 m; l0 5 m) holds every lane of the
# 2- and 4-follower fleets, and the same model flies 2, 4 and 6 followers
# (docs/learning.md, "One follower policy for any fleet size").
# Randomised per episode: the pipeline (a bank of 16 random-curvature pipelines beside the
# paper's), the start (anywhere along the pipeline, 1.5 m / 0.3 rad noise around the slots: two
# vehicles 7 m apart start at least 7 - 2 x 1.5 x sqrt(2) = 2.76 m apart, beyond the 2 m
# collision distance, which the 5 m of the robust config did not keep), a
# Gauss-Markov current of mean 0-0.3 m/s in any direction, random inspection stops. Not
# randomised: the channel (one preset per env, no per-episode draw) and leader failures (one
# fixed time for every sub-env).
# Budget: max_wall_time_s 600 s on the 2-core machine.
env:
  kind: formation_residual
  leader_variant: paper
  options:
    n_followers: 6
    observed_senders: leader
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
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 128              # x 48 slots (8 scenarios x 6 followers) = 6144 per update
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
num_envs: 8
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
