"""Safety between the controller and the robot: limits, the safe posture, E-stop, sensor faults, the guard, failure exits."""
