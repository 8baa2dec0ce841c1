"""slhsp.envs."""
