# Formation error against bits per second: python -m baselines.pareto --out DIR [--quick].
# Keys: baselines/pareto.py. Units SI; angles in rad. Every setting flies the same seeded
# episodes (episode i of a scenario from seed + i) with the analytic controller; only the
# leading vehicle's broadcast differs.
seed: 30000
episodes: 4                 # per scenario (a scenario may set its own)
variant: feedforward        # the followers' speed law of every analytic policy
scenarios:
  - name: paper             # the paper's Section 5 mission (deterministic): the leader moves as
    episodes: 1             # its followers predict once settled, so messages matter little
    options: {}
  - name: paper_current     # the same mission in the benchmark's Gauss-Markov current (0.3 m/s
    options:                # mean, flowing north): the leader's progress drifts from v_1^d t
      current: {mean_speed_mps: 0.3, speed_std_mps: 0.05, mean_direction_rad: 1.5707963,
                direction_std_rad: 0.2, time_constant_s: 60.0}
periodic:                   # analytic_periodic: a message every period (s), multiples of dt_s
  periods_s: [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0]
event:                      # analytic_event: a message when the followers' prediction is off
  thresholds_m: [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0]   # by more than this (m)
  max_interval_s: 5.0       # heartbeat (s), < the env's leader_timeout_s (10 s)
# Learned transmit gates (train.train_sb3 run folders, model.zip paths or shipped model names),
# each with the env options it was trained for: the shipped gates learned under a 32 bit/s
# budget (one 32-bit message a second at most) at two prices of a message
learned_gates:
  - {model: ppo_leader_gate, setting: "budget=32bps,price=1",
     options: {channel: {message_bits: 32, bandwidth_bps: 32.0, bucket_capacity_bits: 32.0}}}
  - {model: ppo_leader_gate_b10, setting: "budget=32bps,price=10",
     options: {channel: {message_bits: 32, bandwidth_bps: 32.0, bucket_capacity_bits: 32.0}}}
quick:                      # --quick: a reduced grid, short episodes (under a minute)
  episode_length_s: 100.0
  episodes: 2
  periods_s: [0.1, 1.0, 10.0]
  thresholds_m: [0.05, 0.5]
