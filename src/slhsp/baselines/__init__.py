"""slhsp.baselines."""
