# SAC hyperparameters for `ikgym train --algo sac`, RL Zoo layout: env id -> residual mode.
# Chosen by the short search in ikgym.benchmarks.rl.search (results: docs/train_search.md).
# n_timesteps counts environment steps (dt = 0.05 s); the other keys go to
# stable_baselines3.SAC as they are. No env_wrapper: the wrappers (AgentObservation, and
# EpisodeDecision in episode mode) are fixed by the residual mode, not tuned.
ikgym/Planar3R-v0: &sac
  episode:
    n_timesteps: 40000
    policy: MlpPolicy
    learning_rate: 1.0e-3
    batch_size: 64
    buffer_size: 10000
    learning_starts: 64
    gamma: 0.99
    # fixed: "auto" keeps the policy off the box corner where the best constant residual lies
    ent_coef: 0.01
    policy_kwargs:
      net_arch: [64, 64]
  # the search's best SAC step setting, which still scored below the Ritz baseline:
  # PPO is the step-mode algorithm
  step:
    n_timesteps: 30000
    policy: MlpPolicy
    learning_rate: 1.0e-3
    batch_size: 256
    buffer_size: 100000
    learning_starts: 1000
    gamma: 0.99
    train_freq: 1
    gradient_steps: 1
    policy_kwargs:
      net_arch: [64, 64]
  # path agents (ikgym train-paths), as in ppo.yml: n_timesteps counts decisions in
  # paths-linear and paths-polynomial (gamma 0: one decision per path), env steps otherwise
  paths-linear: &sac-paths
    n_timesteps: 2000
    policy: MlpPolicy
    learning_rate: 1.0e-3
    batch_size: 64
    buffer_size: 10000
    learning_starts: 64
    gamma: 0.0
    ent_coef: 0.01
    policy_kwargs:
      net_arch: [64, 64]
  paths-polynomial: *sac-paths
  paths-blend: &sac-paths-step
    n_timesteps: 30000
    policy: MlpPolicy
    learning_rate: 1.0e-3
    batch_size: 256
    buffer_size: 100000
    learning_starts: 1000
    gamma: 0.99
    policy_kwargs:
      net_arch: [64, 64]
  paths-step: *sac-paths-step
ikgym/Puma560-v0: *sac  # not searched on the PUMA: the 3R's settings
