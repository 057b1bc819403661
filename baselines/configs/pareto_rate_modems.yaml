# The learned transmit gate on the rate message against the hand-made triggers on the same
# random mission speed schedule over the three links: the paper's, the Nanomodem and the
# WHOI Micro-Modem (the gate trained on the Nanomodem only: the others are new to it).
# python -m baselines.pareto --config baselines/configs/pareto_rate_modems.yaml --out DIR.
# Keys: baselines/pareto.py. Units SI. The gates: train/configs/ppo_leader_gate_rate.yaml,
# seeds 0, 1, 2 (docs/learning.md); their training and validation seeds are disjoint from
# these (30000..30007).
seed: 30000
episodes: 8
variant: feedforward
scenarios:
  - name: bits_schedule_paper
    options: &schedule {speed_schedule: {segment_s: [20, 60], speed_mps: [0.2, 1.4]},
                        episode_length_s: 400.0}
  - name: bits_schedule_nanomodem
    options: {<<: *schedule, channel: nanomodem}
  - name: bits_schedule_micromodem
    options: {<<: *schedule, channel: micromodem}
periodic:                   # the Micro-Modem's airtime is 3.5 s: no shorter period
  periods_s: [5.0, 10.0, 30.0]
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
