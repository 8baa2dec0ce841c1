"""slhsp.training."""
