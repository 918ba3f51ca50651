"""Fitting a correction policy from session logs: the library and its ``mrmc fit`` command."""
