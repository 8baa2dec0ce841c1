"""slhsp.envs.babyai."""
