"""Wiimote-style orientation: roll and pitch from a controller's accelerometer (thesis 4.3.1)."""
