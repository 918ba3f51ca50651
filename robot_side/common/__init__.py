"""Dependency-free helpers every package shares: lazy tables, config validation, timing percentiles, loop pacing."""
