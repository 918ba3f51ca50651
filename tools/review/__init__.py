"""Offline review of recorded sessions: summary and plots, the 3D body check, dataset export."""
