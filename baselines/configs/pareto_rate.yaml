# The learned transmit gate on the rate message against the hand-made triggers, where bits
# matter: python -m baselines.pareto --config baselines/configs/pareto_rate.yaml --out DIR.
# Keys: baselines/pareto.py; the scenarios are baselines/configs/pareto.yaml's. Units SI.
# The gate (train/configs/ppo_leader_gate_rate.yaml) was trained on the Nanomodem with the
# rate message (message_mode arc_length_rate) on random speed schedules and along-track
# currents; its training and validation seeds are disjoint from these (30000..30007).
seed: 30000
episodes: 8
variant: feedforward
scenarios:
  - name: bits_schedule_nanomodem
    options: {speed_schedule: {segment_s: [20, 60], speed_mps: [0.2, 1.4]},
              episode_length_s: 400.0, channel: nanomodem}
  - name: bits_current_nanomodem
    options: {pipeline: straight, episode_length_s: 300.0, channel: nanomodem,
              current: {mean_speed_mps: 0.25, speed_std_mps: 0.075, max_speed_mps: 0.4,
                        time_constant_s: 60.0, mean_direction_rad: 3.1415927}}
periodic:                   # the Nanomodem's airtime is 1.1 s: no shorter period
  periods_s: [1.2, 2.0, 5.0, 10.0, 30.0]
event:
  thresholds_m: [0.05, 0.1, 0.2, 0.5, 1.0, 2.0]
  max_interval_s: 5.0
messages:
  modes: [arc_length_rate]
  periodic: false
learned_gates:              # the three seeds' best models: train them first (docs/learning.md)
  - {model: runs/gate_rate_s0/best_model.zip, name: gate_rate_s0, setting: "rate,seed=0",
     options: {message_mode: arc_length_rate}}
  - {model: runs/gate_rate_s1/best_model.zip, name: gate_rate_s1, setting: "rate,seed=1",
     options: {message_mode: arc_length_rate}}
  - {model: runs/gate_rate_s2/best_model.zip, name: gate_rate_s2, setting: "rate,seed=2",
     options: {message_mode: arc_length_rate}}
