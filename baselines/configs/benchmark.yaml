# Trained agents vs the paper's analytic controller, on the same seeded episodes.
# Keys: baselines/benchmark.py. Units SI; x east, y north, depth positive down; angles in rad.
# split: train = inside the distribution the shipped models train on (train/configs/*.yaml:
# built-in pipelines, +-8 m / 0.5 rad starts, currents 0.1 +- 0.1 m/s up to 0.4, the paper's
# formation from +-5 m starts, the 32 bit/s budget); heldout = never trained on.
episodes: 16                 # per randomised scenario (deterministic ones set 1); --episodes
                             #   overrides all
seed: 20000                  # episode i of every scenario starts from seed 20000 + i, all policies
variants: [paper, feedforward]   # analytic speed laws (they differ for the followers only)
current_aware_variants: [feedforward]  # the same laws with the current-aware path follower
baselines: true              # also ilos, (formation) analytic_event and (underactuated) lapierre,
                             # see docs/baselines.md
tuned: true                  # also analytic_tuned, ilos_tuned, analytic_event_tuned (configs/tuned/)
runs:                        # trained policies: shipped models by name (agents/pretrained/) or
  - ppo_pipeline             # training run folders (train.train_sb3 --out); --runs overrides,
  - ppo_pipeline_residual    # and --runs with no value flies the analytic policies alone
  - ppo_pipeline_residual_tuned
  - ppo_formation_residual
  - ppo_leader_gate
  - ppo_leader_gate_b10
  - ppo_pipeline_dynamic_residual
device: cpu
quick:                       # the reduced grid of --quick (every scenario and policy); the
  enabled: false             #   --quick flag sets enabled; --episodes still overrides episodes
  episodes: 1                # per scenario
  episode_length_s: 120.0    # each episode cut to at most this (keeps the faults at 100 s)
settling:                    # settled: all of these hold until the episode's end
  path_error_m: 0.25         # |s_e|, |y_e| (looser than the paper reproduction's 0.05 m so that
  heading_error_rad: 0.1     #   a learned policy's steady-state ripple can count as settled)
  delta_s_m: 0.25            # |Delta s| of every follower
scenarios:
  # ---- one AUV (PipelineFollowing-v0) ----
  - name: pipeline_paper     # the paper's leader alone: its initial state, the paper pipeline
    env: pipeline
    split: train
    episodes: 1              # deterministic: no start noise, no current
    options:
      pipeline: paper
      episode_length_s: 300.0
      start: {positions_m: [[30.0, -30.0, 5.0]], headings_rad: 0.0, speed_mps: 0.1}
  - name: pipeline_s_curve_current   # S-curve in a 0.3 m/s current flowing north (Gauss-Markov)
    env: pipeline
    split: train
    options:
      pipeline: s_curve
      episode_length_s: 200.0
      current: {mean_speed_mps: 0.3, speed_std_mps: 0.05, mean_direction_rad: 1.5707963,
                direction_std_rad: 0.2, time_constant_s: 60.0}
  - name: pipeline_cross_current     # the paper's leader in a constant 0.3 m/s current
    env: pipeline                    # flowing north-east, across the first leg (south-east)
    split: train
    episodes: 1
    options:
      pipeline: paper
      episode_length_s: 300.0
      start: {positions_m: [[30.0, -30.0, 5.0]], headings_rad: 0.0, speed_mps: 0.1}
      current: {speed_mps: 0.3, direction_rad: 0.7853982}
  - name: pipeline_rolling_seabed    # sand waves 10 +- 2 m deep along the pipe, 0.05 rad across
    env: pipeline
    split: heldout
    options:
      pipeline: s_curve
      episode_length_s: 200.0
      seabed: rolling
  - name: pipeline_random_start      # any built-in pipeline, wide start noise (10 m, 1 rad:
                                     # wider than the trained 8 m, 0.5 rad)
    env: pipeline
    split: heldout
    options:
      pipeline: random
      episode_length_s: 120.0
      position_noise_m: 10.0
      heading_noise_rad: 1.0
  - name: pipeline_underactuated     # the paper's leader as a REMUS-100 steers: propeller and
    env: pipeline                    # rudder only (2 commands; trained runs of the 3-command
    split: heldout
    episodes: 1                      # vehicles are skipped); ilos and lapierre fly it with its
    options:                         # rudder autopilot, the paper's law assumes lateral thrusters
      pipeline: paper
      vehicle_model: dynamic
      actuation: underactuated
      episode_length_s: 300.0
      start: {positions_m: [[30.0, -30.0, 5.0]], headings_rad: 0.0, speed_mps: 0.1}
  # ---- the formation (formation_v0: leader + 2 followers over the acoustic channel) ----
  - name: formation_paper    # the paper's Section 5 (300 s, deterministic)
    env: formation
    split: train
    episodes: 1
    options: {}
  - name: formation_s_curve_current
    env: formation
    split: heldout
    options:
      pipeline: s_curve
      episode_length_s: 200.0
      position_noise_m: 3.0  # around the formation slots at 20 m along the pipeline
      heading_noise_rad: 0.3
      current: {mean_speed_mps: 0.3, speed_std_mps: 0.05, mean_direction_rad: 1.5707963,
                direction_std_rad: 0.2, time_constant_s: 60.0}
  - name: formation_degraded_channel # 1 Hz broadcast, 20 % Bernoulli loss, range delay, 40 bit/s
    env: formation
    split: heldout
    options:
      broadcast_period_s: 1.0
      channel: {message_bits: 32, bandwidth_bps: 40.0, loss_model: bernoulli,
                loss_probability: 0.2, propagation_delay: true}
  - name: formation_budget_32bps     # the leader may send 32 bit/s: one float32 a second
    env: formation
    split: train
    episodes: 1
    options:
      channel: {message_bits: 32, bandwidth_bps: 32.0, bucket_capacity_bits: 32.0}
  - name: formation_random_start     # the paper's mission from noisy initial states
    env: formation
    split: train
    options:
      position_noise_m: 5.0
      heading_noise_rad: 0.5
      speed_noise_mps: 0.1
  # ---- beyond the paper: currents, faults, burst losses, an uneven seabed ----
  - name: formation_cross_current    # the paper's mission in a constant 0.3 m/s current
    env: formation                   # across its first leg
    split: heldout
    episodes: 1
    options:
      current: {speed_mps: 0.3, direction_rad: 0.7853982}
  - name: formation_leader_stop      # the leader halts at 100 s; follower_1 takes over
    env: formation                   # after the 10 s message timeout
    split: heldout
    episodes: 1
    options: {leader_failure_time: 100.0, leader_failure_mode: stop}
  - name: formation_leader_silent    # the leader flies on but never transmits after 100 s
    env: formation
    split: heldout
    episodes: 1
    options: {leader_failure_time: 100.0, leader_failure_mode: silent}
  - name: formation_burst_loss       # 1 Hz broadcast over a Gilbert-Elliott link: 1/3 of the
    env: formation                   # messages lost, in bursts of 10 on average
    split: heldout
    options:
      broadcast_period_s: 1.0
      channel: {loss_model: gilbert_elliott, ge_p_good_to_bad: 0.05, ge_p_bad_to_good: 0.1,
                ge_loss_good: 0.0, ge_loss_bad: 1.0}
  - name: formation_blackout         # nothing delivered between 100 and 160 s
    env: formation
    split: heldout
    episodes: 1
    options:
      channel: {blackout_start_s: 100.0, blackout_end_s: 160.0}
  - name: formation_rolling_seabed   # the paper's mission over sand waves and a cross slope
    env: formation
    split: heldout
    episodes: 1
    options: {seabed: rolling}
  # ---- held out: what no shipped model trained on ----
  - name: pipeline_meander           # a sine pipeline, 25 m amplitude, 200 m wavelength (tightest
    env: pipeline                    # radius 40.5 m), not among "random"'s built-ins
    split: heldout
    options:
      pipeline: meander
      episode_length_s: 200.0
  - name: pipeline_cross_current_0p5 # the paper's leader in a constant 0.5 m/s current across the
    env: pipeline                    # first leg; the mission speed is 1.25 m/s because a current
    split: heldout                   # is bounded to 0.4 x the mission speed (MAX_CURRENT_FRACTION)
    episodes: 1
    options:
      pipeline: paper
      leader_speed_mps: 1.25
      episode_length_s: 300.0
      start: {positions_m: [[30.0, -30.0, 5.0]], headings_rad: 0.0, speed_mps: 0.1}
      current: {speed_mps: 0.5, direction_rad: 0.7853982}
  - name: pipeline_far_start         # any built-in pipeline from +-20 m off the start
    env: pipeline
    split: heldout
    options:
      pipeline: random
      episode_length_s: 120.0
      position_noise_m: 20.0
      heading_noise_rad: 0.5
  - name: pipeline_dynamic           # the paper's leader on the 3-DOF dynamic model (thrusters)
    env: pipeline
    split: heldout
    episodes: 1
    options:
      pipeline: paper
      vehicle_model: dynamic
      episode_length_s: 300.0
      start: {positions_m: [[30.0, -30.0, 5.0]], headings_rad: 0.0, speed_mps: 0.1}
  - name: pipeline_dynamic_random_start  # the dynamic model from 8 m / 0.5 rad start noise on
    env: pipeline                        # any built-in pipeline in a wandering 0.1 m/s current:
    split: train                         # the force-level models' training distribution
    options:
      pipeline: random
      vehicle_model: dynamic
      episode_length_s: 120.0
      position_noise_m: 8.0
      current: {mean_speed_mps: 0.1, speed_std_mps: 0.1, max_speed_mps: 0.4,
                direction_std_rad: 2.0, time_constant_s: 60.0}
  - name: pipeline_dynamic_cross_current_0p3  # the paper's leader on the dynamic model in a
    env: pipeline                             # constant 0.3 m/s current flowing north-east
    split: heldout
    episodes: 1
    options:
      pipeline: paper
      vehicle_model: dynamic
      episode_length_s: 300.0
      start: {positions_m: [[30.0, -30.0, 5.0]], headings_rad: 0.0, speed_mps: 0.1}
      current: {speed_mps: 0.3, direction_rad: 0.7853982}
  - name: formation_cross_current_0p2  # the paper's mission in a constant 0.2 m/s current
    env: formation
    split: heldout
    episodes: 1
    options:
      current: {speed_mps: 0.2, direction_rad: 0.7853982}
  - name: formation_micromodem       # the WHOI Micro-Modem preset (auv_envs/core/modem.py)
    env: formation
    split: heldout
    episodes: 1
    options: {channel: micromodem}
  - name: formation_nanomodem        # the Newcastle nanomodem preset
    env: formation
    split: heldout
    episodes: 1
    options: {channel: nanomodem}
  - name: formation_4_followers      # a leader and 4 followers (the shipped models saw 2)
    env: formation
    split: heldout
    episodes: 1
    options: {n_followers: 4}
  - name: formation_6_followers
    env: formation
    split: heldout
    episodes: 1
    options: {n_followers: 6}
  - name: formation_dynamic          # the paper's mission on the 3-DOF dynamic model
    env: formation
    split: heldout
    episodes: 1
    options: {vehicle_model: dynamic}
  # ---- scenarios where bits matter (docs/baselines.md): the leader's progress cannot be
  # dead-reckoned from its last message; each with the paper link and both modems, with and
  # without timestamps
  # inspection stops: 2 points of interest per 100 m on average where the leader holds
  # station (flown at the law's v_min, 0.2 m/s) for 30-90 s; the followers predict 1 m/s
  - name: formation_bits_stops_paper
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: &b_stops {inspection_stops: {per_100m: 2, duration_s: [30, 90], speed_mps: 0.0},
               episode_length_s: 400.0}
  - name: formation_bits_stops_nanomodem
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_stops, channel: nanomodem}
  - name: formation_bits_stops_nanomodem_ts
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_stops, channel: {preset: nanomodem, timestamped: true}}
  - name: formation_bits_stops_micromodem
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_stops, channel: micromodem}
  - name: formation_bits_stops_micromodem_ts
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_stops, channel: {preset: micromodem, timestamped: true}}
  # a random mission speed schedule: 20-60 s segments at 0.2-1.4 m/s (nominal 1 m/s)
  - name: formation_bits_schedule_paper
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: &b_schedule {speed_schedule: {segment_s: [20, 60], speed_mps: [0.2, 1.4]},
               episode_length_s: 400.0}
  - name: formation_bits_schedule_nanomodem
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_schedule, channel: nanomodem}
  - name: formation_bits_schedule_nanomodem_ts
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_schedule, channel: {preset: nanomodem, timestamped: true}}
  - name: formation_bits_schedule_micromodem
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_schedule, channel: micromodem}
  - name: formation_bits_schedule_micromodem_ts
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_schedule, channel: {preset: micromodem, timestamped: true}}
  # an along-track Gauss-Markov current on the straight pipeline, a head current (flowing
  # west, against the survey): 0.25 +- 0.075 m/s, capped at the 0.4 m/s bound (0.4 x the
  # mission speed), 60 s correlation time; the leader's ground speed is about 0.75 m/s
  - name: formation_bits_current_paper
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: &b_current {pipeline: straight, episode_length_s: 300.0,
               current: {mean_speed_mps: 0.25, speed_std_mps: 0.075, max_speed_mps: 0.4,
                         time_constant_s: 60.0, mean_direction_rad: 3.1415927}}
  - name: formation_bits_current_nanomodem
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_current, channel: nanomodem}
  - name: formation_bits_current_nanomodem_ts
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_current, channel: {preset: nanomodem, timestamped: true}}
  - name: formation_bits_current_micromodem
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_current, channel: micromodem}
  - name: formation_bits_current_micromodem_ts
    env: formation
    split: heldout
    quick: false       # long episodes: the full run only
    options: {<<: *b_current, channel: {preset: micromodem, timestamped: true}}
