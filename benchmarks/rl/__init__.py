"""Reinforcement learning: trained agents as leaderboard methods, training and its search."""

#: the robots the path study runs on (its closed-path distribution exists for these)
PATH_ROBOTS = ("planar3r", "puma560")
