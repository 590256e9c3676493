"""ikgym.benchmarks."""
