"""slhsp.experiments."""
