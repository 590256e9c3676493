"""One-off studies behind the README: the PUMA coefficients, the paper's IK runs."""
