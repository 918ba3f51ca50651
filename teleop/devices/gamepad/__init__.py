"""pygame gamepad/joystick device (axes, buttons, hats; unplug and re-plug while running)."""
