"""ikgym.fitting."""
