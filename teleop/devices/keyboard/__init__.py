"""Keyboard as a teacher device (arrow keys / WASD -> axes, space -> deadman)."""
