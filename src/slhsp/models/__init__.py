"""slhsp.models."""
