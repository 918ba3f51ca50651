"""MRM+C obstacle avoidance (thesis chapters 6 and 7): three resolutions (low, medium, high)
with their destination algorithms (figs. 6.4-6.6), per-resolution correction databases, the
elaboration database, the arbitrator (figs. 3.3, 3.4), trials and a scripted teacher.

- :mod:`.resolutions`: f_state / f_action / destination, thresholds, similarities.
- :mod:`.models`: LowModel, MediumModel, HighModel.
- :mod:`.arbitrator`: MODES, ObstacleDatabases, ObstacleMRMC (decide / train_decision).
- :mod:`.behaviour`: run_trial, TrialConfig (the setups: robot_side.tasks.field_setups).
- :mod:`.teacher`: ScriptedObstacleTeacher, the scripted teacher's review policy;
  :mod:`.planner` (FieldPlanner, its cost-to-go) and :mod:`.valuation` (what a walk is worth, a pure function).
"""
