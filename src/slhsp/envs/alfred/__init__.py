"""slhsp.envs.alfred."""
