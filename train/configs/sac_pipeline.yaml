# SAC on auv_envs/PipelineFollowing-v0 (same task as ppo_pipeline.yaml). Off-policy: fewer
# transitions than PPO but one gradient step per 8 of them, which dominates on a CPU.
# Budget: 200k transitions: 395 s on the 2-core CPU machine beside two other trainings (506
# steps/s). Not enough: mean |y_e| 16 m and 38 % of the test episodes lost (docs/learning.md).
env:
  kind: pipeline
  options:
    fine_error_scale_m: 0.5   # tanh(s_e / 0.5 m), tanh(y_e / 0.5 m), tanh(psi_e / 0.1 rad) appended
                              # to the observation: centimetre errors become visible (without
                              # them PPO stalled at 3-4x the analytic law's steady error)
    pipeline: random
    episode_length_s: 200.0
    randomize_start: true
    position_noise_m: 8.0
    reward_weights:           # the env's defaults but progress 0.5 -> 0.25 and speed 0.5 -> 2:
      progress: 0.25          # with both at 0.5 the reward is flat in speed above v_d (+0.5 v/v_d
      speed: 2.0              # - 0.5 (v - v_d)) and PPO flew at ~2 m/s; progress 0.25 alone
                              # still gave ~1.6 m/s (closing y_e faster pays); this pins 1 m/s
    current: {mean_speed_mps: 0.1, speed_std_mps: 0.1, max_speed_mps: 0.4,
              direction_std_rad: 2.0, time_constant_s: 60.0}
algo:
  name: SAC
  policy: MlpPolicy
  hyperparameters:
    buffer_size: 300000       # holds the whole run
    learning_starts: 10000    # uniform random actions first (1250 steps of 8 envs)
    batch_size: 256
    learning_rate: 3.0e-4
    gamma: 0.99
    tau: 0.005
    train_freq: 1             # every vector step (8 transitions) ...
    gradient_steps: 1         # ... 1 update: one per 8 transitions (CPU budget: ~8 ms each)
    ent_coef: auto            # entropy temperature tuned to the target entropy -act_dim
  policy_kwargs:
    net_arch: [128, 128]      # 256x256 costs 2x per update on this CPU
    activation_fn: relu
normalize_reward: true        # the replay buffer keeps raw rewards; SB3 scales them at sampling
total_timesteps: 200000
num_envs: 8
seed: 0
device: cpu
torch_threads: 1            # 2-3x faster than 2 threads on the 2-core machine (measured)
checkpoint_every_steps: 50000  # checkpoints/model_<steps>.zip (--resume continues)
tensorboard: true           # SB3's logger into OUT/tensorboard (tensorboard --logdir OUT)
eval:
  episodes: 16
  every_steps: 50000
  seed: 10000
  options: {}
