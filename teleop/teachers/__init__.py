"""Scripted teachers that play the human for a skill: the walk (:mod:`teleop.teachers.walk_teacher`),
dribbling (:mod:`teleop.teachers.dribble_teacher`) and obstacle avoidance
(:mod:`teleop.teachers.obstacle_teacher`, with its planner and valuation). Each judges what a
person at the robot or the field sees, handed to it by whoever runs the session."""
