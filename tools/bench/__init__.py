"""Benchmarks as commands that print their figures, the real-process rigs they use, and the behaviour fingerprint."""
