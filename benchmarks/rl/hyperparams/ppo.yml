# PPO hyperparameters for `ikgym train --algo ppo`, RL Zoo layout: env id -> residual mode.
# Chosen by the short search in ikgym.benchmarks.rl.search (results: docs/train_search.md).
# n_timesteps counts environment steps (dt = 0.05 s) in both modes, where the learning curves
# recorded in the agents' cards have flattened on the 3R; the other keys go to
# stable_baselines3.PPO as they are. No env_wrapper: the wrappers (AgentObservation, and
# EpisodeDecision in episode mode) are fixed by the residual mode, not tuned.
ikgym/Planar3R-v0: &ppo
  episode:  # one decision per episode: n_steps counts decisions (whole episodes)
    n_timesteps: 40000
    policy: MlpPolicy
    n_steps: 32
    batch_size: 32
    n_epochs: 10
    learning_rate: 1.0e-3
    gamma: 0.99
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [64, 64]
      log_std_init: 0.0
  step:
    n_timesteps: 200000
    policy: MlpPolicy
    n_steps: 1024
    batch_size: 128
    n_epochs: 10
    learning_rate: 3.0e-4
    gamma: 0.99
    gae_lambda: 0.95
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [64, 64]
      log_std_init: -1.0
  # path agents (ikgym train-paths): a new closed path every episode (benchmarks/rl/generalize).
  # paths-linear, paths-polynomial: one residual per path, a contextual bandit (gamma 0), so
  # n_timesteps counts decisions (training paths, one cycle each at dt = 0.1 s);
  # paths-blend, paths-step: a decision every step, n_timesteps counts env steps
  paths-linear: &ppo-paths
    n_timesteps: 2000
    policy: MlpPolicy
    n_steps: 64
    batch_size: 64
    n_epochs: 10
    learning_rate: 1.0e-3
    gamma: 0.0
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [64, 64]
      log_std_init: -0.5
  paths-polynomial: *ppo-paths
  paths-blend: &ppo-paths-step
    n_timesteps: 30000
    policy: MlpPolicy
    n_steps: 1024
    batch_size: 128
    n_epochs: 10
    learning_rate: 3.0e-4
    gamma: 0.99
    gae_lambda: 0.95
    ent_coef: 0.0
    policy_kwargs:
      net_arch: [64, 64]
      log_std_init: -1.0
  paths-step: *ppo-paths-step
ikgym/Puma560-v0: *ppo  # not searched on the PUMA: the 3R's settings
