"""Scripted teacher: corrections as a function of time or of the robot's broadcast state."""
