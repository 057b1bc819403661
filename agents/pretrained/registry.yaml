# The shipped models of agents/pretrained/: NAME -> a one-line description (and, optionally,
# the env kind and the benchmark scenarios it is meant for). The index TrainedPolicy.load(NAME)
# uses is the folder agents/pretrained/NAME/ holding a model.zip (agents.trained.pretrained_names);
# every entry here has such a folder (tests/test_pretrained.py checks it). Written by
# python -m train.ship (test: the shipped model re-evaluated on its first test episodes).
ppo_formation_residual:
  description: PPO residual for both followers (shared), the leader analytic (seed
    1)
  kind: formation_residual
  algo: PPO
  seed: 1
  timesteps: 500000
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.35067966765521685
    steady_abs_y_e_m: 0.006517257172652309
    mean_abs_delta_s_m: 1.3360045783271142
    bits_per_s: 320.0
    mean_return: -2661.1362278488173
    lost_frac: 0.0
ppo_formation_shared:
  description: PPO, one network for both followers with lane mirroring on 300 s missions,
    the leader analytic (seed 2 of 3, best validation model)
  kind: formation_shared
  algo: PPO
  seed: 2
  timesteps: 6004736
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.4963294461185074
    steady_abs_y_e_m: 0.09987371567463915
    mean_abs_delta_s_m: 0.5265214315672476
    bits_per_s: 154.55555555555554
    mean_return: -4145.213552723144
    lost_frac: 0.0
ppo_leader_gate:
  description: PPO transmit gate of the leader under a 32 bit/s budget at a price
    of 1 per budget share (seed 1)
  kind: leader_gate
  algo: PPO
  seed: 1
  timesteps: 401408
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.5276502864915428
    steady_abs_y_e_m: 0.09071391971280916
    mean_abs_delta_s_m: 2.0523289029418033
    bits_per_s: 15.066666666666666
    mean_return: -4373.066993774384
    lost_frac: 0.0
ppo_leader_gate_b10:
  description: PPO transmit gate of the leader under a 32 bit/s budget at a price
    of 10 per budget share (seed 1)
  kind: leader_gate
  algo: PPO
  seed: 1
  timesteps: 100000
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.5299491711868103
    steady_abs_y_e_m: 0.09177327360350401
    mean_abs_delta_s_m: 2.199983029797054
    bits_per_s: 6.4
    mean_return: -4648.268329211196
    lost_frac: 0.0
ppo_pipeline:
  description: PPO, one AUV on any built-in pipeline in currents of 0.1 +- 0.1 m/s
    (seed 3 of 3, best validation model)
  kind: pipeline
  algo: PPO
  seed: 3
  timesteps: 2750016
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.2307959574884802
    steady_abs_y_e_m: 0.06430014402047267
    mean_abs_delta_s_m: null
    bits_per_s: null
    mean_return: -234.82020224503296
    lost_frac: 0.0
ppo_pipeline_residual:
  description: 'PPO residual: the current-aware analytic law plus a correction of
    at most 0.2 per action (seed 1)'
  kind: pipeline_residual
  algo: PPO
  seed: 1
  timesteps: 250016
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.23263440803175137
    steady_abs_y_e_m: 0.037775208481866704
    mean_abs_delta_s_m: null
    bits_per_s: null
    mean_return: -401.7523257610721
    lost_frac: 0.0
