"""M+C ball dribbling (thesis chapter 5) on the domain-independent core ``robot_side.mc``.

- :mod:`.state`: the state vector S = <dist_1..dist_15, goal_1..goal_15> (cm, flags).
- :mod:`.model`: the Model: action selection (fig. 5.4, Gamma = 0.5) and dribble direction
  selection (fig. 5.5).
- :mod:`.similarity`: the state similarity of fig. 5.6 (goal-slot overlap, K = 5).
- :mod:`.correction`: the correction database for both decision levels.
- :mod:`.reuse`: substitution above tau = 0.9 (fig. 5.7) at both levels: :class:`DribbleMC`.
- :mod:`.behaviour`: the dribbling behaviour (FSM of fig. 5.3) on the field world's skills.

The scripted teacher that trains it is the teacher's side's (teleop.teachers.dribble_teacher).
"""
