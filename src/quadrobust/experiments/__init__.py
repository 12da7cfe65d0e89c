"""Experiments built from runs: the chapter reproduction (and, later, Monte Carlo and tuning)."""
