"""MRM+C obstacle avoidance (thesis chapters 6 and 7): three resolutions (low, medium, high)
with their destination algorithms (figs. 6.4-6.6), per-resolution correction databases, the
elaboration database, the arbitrator (figs. 3.3, 3.4) and trials; the scripted teacher that trains
it is the teacher's side's (teleop.teachers.obstacle_teacher).

- :mod:`.resolutions`: f_state / f_action / destination, thresholds, similarities.
- :mod:`.models`: LowModel, MediumModel, HighModel.
- :mod:`.arbitrator`: MODES, ObstacleDatabases, ObstacleMRMC (decide / train_decision).
- :mod:`.behaviour`: run_trial, TrialConfig (the setups: robot_side.tasks.field_setups).
"""
