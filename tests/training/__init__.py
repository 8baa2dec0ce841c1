"""Tests of slhsp.training."""
