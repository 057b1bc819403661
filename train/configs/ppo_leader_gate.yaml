# PPO on the leader's transmit gate (env kind leader_gate, agents/learned_gate.py): every vehicle
# flies the analytic law (feed-forward speed law), only the leader's decision to broadcast s_1
# is learned, against the followers' error in s_1 and the bits it puts on the channel. The first
# message and a heartbeat every 5 s (the followers take over after 10 s of silence) are sent
# whatever the gate says. The budget is the benchmark's formation_budget_32bps: one float32 a
# second at most (bucket of one message).
# Budget: 400k gate decisions: 146-236 s on the 2-core machine beside two other trainings.
# Keys: train/config.py; env options: auv_envs/tasks/options.py. Units SI.
env:
  kind: leader_gate
  gate:
    objective: information    # the cost is the followers' error in the leader's position (the
                              # part of |Delta s| the gate controls; with |Delta s| itself PPO
                              # sent every message the budget allowed, see agents/learned_gate.py)
    formation_weight: 10.0    # per m of that error: 0.1 m costs 1 per step
    bits_weight: 1.0          # times the share of the 32 bit/s budget a step uses: a 32-bit
                              # message costs 1.0 * 32 / (32 * 0.1) = 10, as much as a 1 m
                              # error for one step (the shipped gates: 1 and 10; at 0.3 the
                              # gate sends every message the budget allows)
    max_interval_s: 5.0
    variant: feedforward
  options:
    pipeline: paper           # the analytic followers need one mission pipeline (their lanes);
                              # its bends are where the leader departs from the prediction
    episode_length_s: 120.0
    position_noise_m: 5.0     # start transients: the leader's speed differs from v_1^d
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
    channel: {message_bits: 32, bandwidth_bps: 32.0, bucket_capacity_bits: 32.0}
    current:                  # a different current in every episode (0.1 +- 0.1 m/s)
      mean_speed_mps: 0.1
      speed_std_mps: 0.1
      max_speed_mps: 0.4
      direction_std_rad: 2.0
      time_constant_s: 60.0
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
    ent_coef: 0.01            # keep trying to send while the value function learns
  policy_kwargs:
    net_arch: {pi: [32, 32], vf: [64, 64]}
    activation_fn: tanh
normalize_reward: true
total_timesteps: 400000       # scenario steps (= gate decisions)
num_envs: 16
seed: 0
device: cpu
torch_threads: 1
checkpoint_every_steps: 200000
tensorboard: true
eval:
  episodes: 8                 # validation: seeds 10000..10007
  every_steps: 100000
  seed: 10000
  options: {}
