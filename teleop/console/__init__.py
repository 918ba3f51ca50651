"""The teacher console for the task domains (thesis 5.6.1, 6.1.4, fig. 6.7).

- :mod:`.state_codec`: the decision broadcast (RobotState layout) and the teacher commands.
- :mod:`.widgets`: buttons and the radio arc, with hit-testing.
- :mod:`.view`: drawing the field, the slots, the destination and the panel.
- :mod:`.app`: the console app (Zenoh in and out, ~30 Hz frames, screenshots).
- :mod:`.robot_link`: the robot's end: publish decisions, store commands in the databases.
- :mod:`.cli`: ``mrmc console``.
"""
