"""slhsp.evaluation."""
