"""One vocabulary (robot_side.link.vocabulary): the sensor layout and the signal names every side uses."""

from __future__ import annotations

import numpy as np
import pytest

from robot_side.endpoints.protocol import SensorFrame
from robot_side.link.vocabulary import (
    JOINT_SIGNAL_NAMES,
    MODEL_SENSOR_NAMES,
    MODEL_SENSOR_UNITS,
    OLD_SIGNAL_NAMES,
    SIGNAL_UNITS,
    TASK_SIGNAL_NAMES,
    current_signal_name,
    model_sensor_vector,
    signal_names,
    space_of_signals,
)


def test_the_sensor_vector_follows_the_names():
    frame = SensorFrame(t_mono_ns=0, accelerometer_mps2=np.array([1.0, 2.0, 3.0]),
                        gyroscope_radps=np.array([4.0, 5.0, 99.0]), torso_angle_rad=np.array([6.0, 7.0]),
                        joint_positions_rad=np.zeros(26), fsr_kg=np.zeros(8))
    v = model_sensor_vector(frame)
    assert v.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]  # the gyroscope's z is not a model sensor
    assert MODEL_SENSOR_NAMES[3] == "GyroscopeX" and MODEL_SENSOR_UNITS[3] == "rad/s"
    assert len(MODEL_SENSOR_NAMES) == len(MODEL_SENSOR_UNITS) == v.shape[0]


def test_every_side_names_the_signals_alike():
    from robot_side.walk.cycle import MODEL_SENSOR_NAMES as cycle_sensors
    from robot_side.walk.joint_space import SIGNAL_NAMES as joint_mapping
    from robot_side.walk.policies import policy_space
    from robot_side.walk.task_space import TASK_SIGNAL_NAMES as task_mapping
    from robot_side.link.wire import CorrectionSpace
    from teleop.conditioning import SIGNAL_NAMES as teleop_names
    from teleop.teachers.walk_teacher import WalkTeacherConfig
    from tools.logs.walk_log import WalkSessionLog

    assert cycle_sensors is MODEL_SENSOR_NAMES
    assert joint_mapping == JOINT_SIGNAL_NAMES and task_mapping == TASK_SIGNAL_NAMES
    assert teleop_names[CorrectionSpace.JOINT] == JOINT_SIGNAL_NAMES
    assert teleop_names[CorrectionSpace.TASK] == TASK_SIGNAL_NAMES  # once x_left .. y_right here
    assert WalkTeacherConfig(space="task").channels == TASK_SIGNAL_NAMES
    n = 2
    log = WalkSessionLog(source="t", tick=np.arange(n), time_s=np.zeros(n), phase=np.zeros(n, dtype=np.int64),
                         sensors_raw=np.zeros((n, 7)), sensors_smoothed=np.zeros((n, 7)),
                         received=np.zeros((n, 4)), intervening=np.zeros(n, dtype=bool), applied=np.zeros((n, 4)),
                         space="task")
    assert log.signal_names == TASK_SIGNAL_NAMES

    class _Policy:
        action_names = TASK_SIGNAL_NAMES

    assert policy_space(_Policy()) == "task"
    assert SIGNAL_UNITS == {"joint": "rad", "task": "m"}


def test_old_names_map_to_todays():
    assert {current_signal_name(old) for old in OLD_SIGNAL_NAMES} == set(TASK_SIGNAL_NAMES)
    assert current_signal_name("C_roll_left") == "C_roll_left"
    assert space_of_signals(("x_left", "y_left", "x_right", "y_right")) == "task"
    assert space_of_signals(JOINT_SIGNAL_NAMES) == "joint" and space_of_signals(("a", "b")) is None
    with pytest.raises(ValueError, match="polar"):
        signal_names("polar")
