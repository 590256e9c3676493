"""Reinforcement learning: trained agents as leaderboard methods, training and its search."""

#: the robots the path study runs on (its closed-path distribution exists for these)
PATH_ROBOTS = ("planar3r", "puma560")
#: what a path agent's decision earns: the cycle's return at its training step, or the
#: held-out test's score (:mod:`~.decisions`)
REWARDS = ("return", "metric")
