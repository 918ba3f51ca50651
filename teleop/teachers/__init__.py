"""Scripted teachers that play the human for a skill (the walk: :mod:`teleop.teachers.walk_teacher`)."""
