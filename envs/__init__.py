"""ikgym.envs."""
