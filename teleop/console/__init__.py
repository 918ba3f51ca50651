"""The teacher console for the task domains (thesis 5.6.1, 6.1.4, fig. 6.7).

The decision broadcast and the teacher commands are :mod:`robot_side.link.task_wire`; the robot's
end of the link is ``robot_side.tasks.console_link``.

- :mod:`.widgets`: buttons and the radio arc, with hit-testing.
- :mod:`.view`: drawing the field, the slots, the destination and the panel.
- :mod:`.app`: the console app (Zenoh in and out, ~30 Hz frames, screenshots).
- :mod:`.cli`: ``mrmc console``.
"""
