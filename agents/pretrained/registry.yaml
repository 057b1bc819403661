# The shipped models of agents/pretrained/: NAME -> a one-line description (and, optionally,
# the env kind and the benchmark scenarios it is meant for). The index TrainedPolicy.load(NAME)
# uses is the folder agents/pretrained/NAME/ holding a model.zip or, for a MAPPO fleet (algo: MAPPO),
# a policy.pt (agents.shipped.pretrained_names);
# every entry here has such a folder (tests/test_pretrained.py checks it). Written by
# python -m train.ship (test: the shipped model re-evaluated on its first test episodes).
mappo_formation_residual:
  description: 'MAPPO fleet: the leader''s transmit gate and residual followers (shared,
    on the tuned analytic law) trained jointly, the leader''s motion analytic (seed
    0 of 3, best validation model)'
  kind: formation
  algo: MAPPO
  seed: 0
  timesteps: 122880
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.2605794913955982
    steady_abs_y_e_m: 0.0007083873219670911
    mean_abs_delta_s_m: 1.2122016977286492
    bits_per_s: 320.0
    fleet_bits_per_s: 320.0
    mean_return: -2195.4331320541387
    lost_frac: 0.0
    failed_frac: 0.0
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
    mean_abs_y_e_m: 0.35067966770619813
    steady_abs_y_e_m: 0.006517257167074268
    mean_abs_delta_s_m: 1.3360045784169092
    bits_per_s: 320.0
    fleet_bits_per_s: 320.0
    mean_return: -2661.210869157272
    lost_frac: 0.0
    failed_frac: 0.0
ppo_formation_shared:
  withdrawn:
    reason: it failed benchmark episodes (4 % of the training split's, 23 % of the
      held-out split's, 16 episodes per randomised scenario; collisions and lost vehicles
      in cross currents, after a leader failure, at inspection stops and from random
      starts)
    replaced_by: ppo_formation_residual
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
    fleet_bits_per_s: 15.066666666666666
    mean_return: -4373.136551138197
    lost_frac: 0.0
    failed_frac: 0.0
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
    fleet_bits_per_s: 6.4
    mean_return: -4648.294757389827
    lost_frac: 0.0
    failed_frac: 0.0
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
    mean_abs_y_e_m: 0.23079595735283004
    steady_abs_y_e_m: 0.06430014373327911
    mean_abs_delta_s_m: null
    bits_per_s: null
    fleet_bits_per_s: null
    mean_return: -234.82020284084734
    lost_frac: 0.0
    failed_frac: 0.0
ppo_pipeline_dynamic_residual:
  description: 'PPO residual at the force level (vehicle_model dynamic, fully actuated):
    the tuned current-aware analytic law through its inner loop plus a correction
    of at most 0.2 per action (seed 3 of 3, best validation model)'
  kind: pipeline_residual
  algo: PPO
  seed: 3
  timesteps: 100000
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.25009001920914964
    steady_abs_y_e_m: 0.033602750653924256
    mean_abs_delta_s_m: null
    bits_per_s: null
    fleet_bits_per_s: null
    mean_return: 881.7551056396885
    lost_frac: 0.0
    failed_frac: 0.0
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
    mean_abs_y_e_m: 0.23263440801649848
    steady_abs_y_e_m: 0.03777520846862309
    mean_abs_delta_s_m: null
    bits_per_s: null
    fleet_bits_per_s: null
    mean_return: -401.75232574194104
    lost_frac: 0.0
    failed_frac: 0.0
ppo_pipeline_residual_tuned:
  description: PPO residual on the tuned current-aware analytic law, one AUV, kinematic
    model (seed 2)
  kind: pipeline_residual
  algo: PPO
  seed: 2
  timesteps: 100000
  model: best
  test_episodes: 4
  test:
    mean_abs_y_e_m: 0.3238510865198914
    steady_abs_y_e_m: 0.00889732906568389
    mean_abs_delta_s_m: null
    bits_per_s: null
    fleet_bits_per_s: null
    mean_return: 742.2662128391819
    lost_frac: 0.0
    failed_frac: 0.0
