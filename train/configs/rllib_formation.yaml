# Multi-agent PPO (RLlib, new API stack) on the PettingZoo formation env (formation_v0): one
# policy for the leader, one shared by both followers (the lane offsets d and l0 are in each
# follower's observation, so the shared policy knows which slot it keeps).
#   python -m train.train_rllib --config train/configs/rllib_formation.yaml --out runs/rllib
#   ... --address HOST:6379 --num-env-runners 32      # on an existing Ray cluster
# Keys: train/train_rllib.py (module docstring); docs/rllib.md.
trainer: rllib
env:
  leader: learned             # learned: a "leader" policy; analytic: the paper's law flies it
  leader_variant: paper       # the analytic law's speed-law variant (leader: analytic only)
  # Per-step rewards reach -50 (a vehicle far off its lane) and episode returns -1e4, so the
  # value targets of PPO would be in the thousands: RLlib's vf_clip_param (10 by default)
  # clips the squared value error at 10 and the value loss then sits at the clip with zero
  # gradient. The agents learn on reward * reward_scale (returns of order 10-100), and
  # vf_clip_param below is raised to match; logged returns are also given unscaled.
  reward_scale: 0.01
  options:                    # keyword arguments of auv_envs.formation_v0.parallel_env
    pipeline: paper
    episode_length_s: 120.0
    position_noise_m: 5.0
    heading_noise_rad: 0.5
    speed_noise_mps: 0.1
algo:
  name: PPO
  hyperparameters:            # keyword arguments of PPOConfig.training (RLlib's names)
    lr: 3.0e-4
    gamma: 0.99
    lambda_: 0.95
    clip_param: 0.2
    vf_clip_param: 1000.0     # squared error of the scaled value; 10 (RLlib's default) clips
    vf_loss_coeff: 0.5
    entropy_coeff: 0.0
    grad_clip: 0.5
    train_batch_size_per_learner: 8000   # env steps per iteration (x 3 agent steps)
    minibatch_size: 1000
    num_epochs: 10
  model:                      # fields of ray.rllib.core.rl_module.default_model_config
    fcnet_hiddens: [64, 64]
    fcnet_activation: tanh
    vf_share_layers: false
ray:
  address: null               # null: a local Ray; "auto" or HOST:PORT: an existing cluster
  num_env_runners: 1          # remote sampling actors (0: sample in the driver)
  num_envs_per_env_runner: 1
  num_cpus_per_env_runner: 1
  num_learners: 0             # 0: learn in the driver
  num_cpus: null              # local Ray only: CPUs it may use (null: all)
  sample_timeout_s: 60.0      # an env runner's time to return samples (RLlib's default); an
                              # iteration with none is an error: raise it on a busy machine
iterations: 50                # PPO iterations (x train_batch_size_per_learner env steps)
checkpoint_every: 10          # also checkpoint every this many iterations (0: only the last)
seed: 0
eval:
  episodes: 8                 # seeded formation episodes, trained vs analytic (0: none)
  seed: 10000                 # episode i uses seed + i
  options: {}                 # overrides of env.options for evaluation only
