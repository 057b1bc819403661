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
  # ---- scenarios where bits matter (docs/baselines.md): the leader's progress cannot be
  # dead-reckoned from its last message; each with the paper link and both modems, with and
  # without timestamps
  # inspection stops: 2 points of interest per 100 m on average where the leader holds
  # station (flown at the law's v_min, 0.2 m/s) for 30-90 s; the followers predict 1 m/s
  - name: bits_stops_paper
    options: &p_stops {inspection_stops: {per_100m: 2, duration_s: [30, 90], speed_mps: 0.0},
               episode_length_s: 400.0}
  - name: bits_stops_nanomodem
    quick: false
    options: {<<: *p_stops, channel: nanomodem}
  - name: bits_stops_nanomodem_ts
    quick: false
    options: {<<: *p_stops, channel: {preset: nanomodem, timestamped: true}}
  - name: bits_stops_micromodem
    quick: false
    options: {<<: *p_stops, channel: micromodem}
  - name: bits_stops_micromodem_ts
    quick: false
    options: {<<: *p_stops, channel: {preset: micromodem, timestamped: true}}
  # a random mission speed schedule: 20-60 s segments at 0.2-1.4 m/s (nominal 1 m/s)
  - name: bits_schedule_paper
    options: &p_schedule {speed_schedule: {segment_s: [20, 60], speed_mps: [0.2, 1.4]},
               episode_length_s: 400.0}
  - name: bits_schedule_nanomodem
    quick: false
    options: {<<: *p_schedule, channel: nanomodem}
  - name: bits_schedule_nanomodem_ts
    quick: false
    options: {<<: *p_schedule, channel: {preset: nanomodem, timestamped: true}}
  - name: bits_schedule_micromodem
    quick: false
    options: {<<: *p_schedule, channel: micromodem}
  - name: bits_schedule_micromodem_ts
    quick: false
    options: {<<: *p_schedule, channel: {preset: micromodem, timestamped: true}}
  # an along-track Gauss-Markov current on the straight pipeline, a head current (flowing
  # west, against the survey): 0.25 +- 0.075 m/s, capped at the 0.4 m/s bound (0.4 x the
  # mission speed), 60 s correlation time; the leader's ground speed is about 0.75 m/s
  - name: bits_current_paper
    options: &p_current {pipeline: straight, episode_length_s: 300.0,
               current: {mean_speed_mps: 0.25, speed_std_mps: 0.075, max_speed_mps: 0.4,
                         time_constant_s: 60.0, mean_direction_rad: 3.1415927}}
  - name: bits_current_nanomodem
    quick: false
    options: {<<: *p_current, channel: nanomodem}
  - name: bits_current_nanomodem_ts
    quick: false
    options: {<<: *p_current, channel: {preset: nanomodem, timestamped: true}}
  - name: bits_current_micromodem
    quick: false
    options: {<<: *p_current, channel: micromodem}
  - name: bits_current_micromodem_ts
    quick: false
    options: {<<: *p_current, channel: {preset: micromodem, timestamped: true}}
periodic:                   # analytic_periodic: a message every period (s), multiples of dt_s
  periods_s: [0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 30.0, 60.0, 120.0, 400.0]  # the ladder:
  # 0.1 s (every step) the richest; 60 s the slowest the followers can use (a message's age
  # reads as unknown beyond 64 s); 400 s the cheapest, once per mission (a message at t = 0
  # only) on every scenario here, pure dead reckoning (docs/baselines.md, section 4)
event:                      # analytic_event: a message when the followers' prediction is off
  thresholds_m: [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0]   # by more than this (m)
  max_interval_s: 5.0       # heartbeat (s), < the env's leader_timeout_s (10 s)
messages:                   # hand-made messages (auv_envs.core.messages) under the same trigger at
  modes: [arc_length_rate, arc_length_timestamp, next_stop]  # event.thresholds_m: s_1 with its
  periodic: false           # rate, with its send time, with the leader's next planned stop
                            # (true: also under the periodic broadcast at periodic.periods_s;
                            # their steps do not take the fused path: 3x the runs, hours)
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
