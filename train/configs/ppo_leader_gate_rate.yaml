# PPO on the leader's transmit gate (env kind leader_gate, agents/learned_gate.py) for the rate
# message (message_mode arc_length_rate: the leader sends s_1 and ds_1/dt, the followers
# dead-reckon with the sent rate) on the Newcastle Nanomodem (512-bit packets, 1.1 s airtime,
# range delay, collisions). Every vehicle flies the analytic law (feed-forward speed law); only
# the leader's decision to broadcast is learned, against the followers' prediction error and
# the bits. The training distribution is the two "bits matter" conditions where a message's
# rate goes stale: a random mission speed schedule (20-60 s segments at 0.2-1.4 m/s) on the
# paper's pipeline, and an along-track Gauss-Markov current on the straight pipeline whose mean
# (0.05-0.35 m/s, within +-0.4 rad of a head current) is drawn per episode. Training, validation
# (seeds 10000..) and test (50000..) seeds are disjoint from baselines.pareto's (30000..).
# Budget: max_wall_time_s 300 s per seed on the 2-core machine shared with other jobs.
# Keys: train/config.py; env options: auv_envs/tasks/options.py. Units SI.
env:
  kind: leader_gate
  gate:
    objective: information    # the cost is the followers' error in the leader's position
    formation_weight: 10.0    # per m of that error: 0.1 m costs 1 per step
    bits_weight: 1.0          # times the share of the 640 bit/s budget a step uses: one
                              # 512-bit packet costs 1.0 * 512 / 64 = 8, a 0.8 m error for a step
    max_interval_s: 5.0
    variant: feedforward
  options:
    message_mode: arc_length_rate
    channel: nanomodem
    episode_length_s: 200.0
    speed_schedule: {segment_s: [20, 60], speed_mps: [0.2, 1.4]}
  mixture:                    # half the scenarios each (evaluation flies env.options: the schedule)
    - {share: 1, options: {}}
    - share: 1
      options:
        speed_schedule: null
        pipeline: straight
        current: {mean_speed_range_mps: [0.05, 0.35], mean_direction_range_rad: [2.74, 3.54],
                  speed_std_mps: 0.075, max_speed_mps: 0.4, time_constant_s: 60.0}
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 512              # x 16 scenarios = 8192 decisions per update
    batch_size: 1024
    n_epochs: 10
    learning_rate: 3.0e-4
    gamma: 0.98               # ~5 s horizon: a message pays off over the next seconds
    gae_lambda: 0.95
    ent_coef: 0.01
  policy_kwargs:
    net_arch: {pi: [32, 32], vf: [64, 64]}
    activation_fn: tanh
normalize_reward: true
total_timesteps: 400000       # scenario steps (= gate decisions), cut by max_wall_time_s
max_wall_time_s: 300.0
num_envs: 16
seed: 0
device: cpu
torch_threads: 1
checkpoint_every_steps: 200000
tensorboard: true
eval:
  episodes: 8                 # validation: seeds 10000..10007 (the schedule)
  every_steps: 80000
  seed: 10000
  test_episodes: 8
  options: {}
