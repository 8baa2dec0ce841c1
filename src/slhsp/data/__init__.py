"""slhsp.data."""
