"""slhsp.viz."""
