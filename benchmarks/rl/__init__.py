"""Reinforcement learning: trained agents as leaderboard methods, training and its search."""
