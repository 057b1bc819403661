# PPO on auv_envs/FormationFollower-v0: follower_1 (7 m to the right of the leader, 5 m behind)
# learns to hold its slot from what it hears over the acoustic channel; the leader and
# follower_2 fly the analytic law (feedforward variant).
# Budget: 1M transitions, roughly 4-6 min on the 2-core CPU machine.
env:
  kind: formation_follower
  options:
    reward_weights:           # the env's defaults but failure 100 -> 12000: a collision, grounding
      failure: 12000.0        # or lost vehicle costs more than the per-step terms of a whole
                              # episode flown by the analytic law (up to 5.5k on 120 s from these
                              # starts) and than their discounted sum (gamma 0.99) at -111 per
                              # step, so ending an episode early never pays (docs/learning.md)
    fine_error_scale_m: 0.5   # tanh(s_e / 0.5 m), tanh(y_e / 0.5 m), tanh(psi_e / 0.1 rad) appended
                              # to the observation: centimetre errors become visible (without
                              # them PPO stalled at 3-4x the analytic law's steady error)
    pipeline: paper           # the analytic vehicles need one known pipeline (no "random")
    episode_length_s: 120.0   # shorter than the paper's 300 s: more starts per budget
    position_noise_m: 5.0     # noise around the paper's initial positions
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
    learner: 1
    reference_variant: feedforward
algo:
  name: PPO
  policy: MlpPolicy
  hyperparameters:
    n_steps: 256              # x 32 envs = 8192 transitions per update
    batch_size: 1024
    n_epochs: 10
    learning_rate: 3.0e-4
    gamma: 0.99
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
  policy_kwargs:
    net_arch: {pi: [64, 64], vf: [64, 64]}
    activation_fn: tanh
    log_std_init: -1.0
normalize_reward: true
total_timesteps: 1000000
num_envs: 32
seed: 0
device: cpu
torch_threads: 1            # 2-3x faster than 2 threads on the 2-core machine (measured)
checkpoint_every_steps: 250000  # checkpoints/model_<steps>.zip (--resume continues)
tensorboard: true           # SB3's logger into OUT/tensorboard (tensorboard --logdir OUT)
eval:
  episodes: 8
  every_steps: 250000
  seed: 10000
  options: {}
