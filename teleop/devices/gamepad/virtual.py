"""A virtual game controller made by SDL itself, for testing the gamepad device for real.

There is no /dev/uinput on the test machines, but SDL (the copy pygame bundles) can attach a
virtual joystick that pygame sees exactly like a plugged-in controller, with JOYDEVICEADDED /
JOYDEVICEREMOVED events when it is attached and detached.
"""

from __future__ import annotations

import ctypes
import glob
import os

from teleop.devices import pygame_host
from teleop.devices.protocol import DeviceError

SDL_JOYSTICK_TYPE_GAMECONTROLLER = 1
_HAT_BITS = {(0, 1): 1, (1, 0): 2, (0, -1): 4, (-1, 0): 8}  # SDL_HAT_UP/RIGHT/DOWN/LEFT


def _load_sdl() -> ctypes.CDLL:
    import pygame

    libdir = os.path.join(os.path.dirname(pygame.__file__), os.pardir, "pygame.libs")
    candidates = sorted(glob.glob(os.path.join(libdir, "libSDL2-2*.so*")))
    if not candidates:
        # A system-wide pygame links the system SDL instead of a bundled copy.
        candidates = ["libSDL2-2.0.so.0"]
    try:
        sdl = ctypes.CDLL(candidates[0])
    except OSError as exc:
        raise DeviceError(f"cannot load SDL2 (looked in {libdir}): {exc}") from exc
    sdl.SDL_GetError.restype = ctypes.c_char_p
    sdl.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int] * 4
    sdl.SDL_JoystickAttachVirtual.restype = ctypes.c_int
    sdl.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
    sdl.SDL_JoystickDetachVirtual.restype = ctypes.c_int
    sdl.SDL_JoystickOpen.argtypes = [ctypes.c_int]
    sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
    sdl.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
    sdl.SDL_JoystickClose.restype = None
    sdl.SDL_JoystickInstanceID.argtypes = [ctypes.c_void_p]
    sdl.SDL_JoystickInstanceID.restype = ctypes.c_int32
    sdl.SDL_JoystickGetDeviceInstanceID.argtypes = [ctypes.c_int]
    sdl.SDL_JoystickGetDeviceInstanceID.restype = ctypes.c_int32
    sdl.SDL_NumJoysticks.restype = ctypes.c_int
    sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
    sdl.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
    sdl.SDL_JoystickSetVirtualHat.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
    for fn in ("SDL_JoystickSetVirtualAxis", "SDL_JoystickSetVirtualButton", "SDL_JoystickSetVirtualHat"):
        getattr(sdl, fn).restype = ctypes.c_int
    return sdl


class VirtualGamepad:
    """An SDL virtual game controller: plug, unplug, and set axes, buttons and hats.

    Use in the thread that owns pygame, as a context manager; values appear to pygame after
    the next event pump.
    """

    def __init__(self, *, n_axes: int = 6, n_buttons: int = 15, n_hats: int = 1) -> None:
        self.n_axes, self.n_buttons, self.n_hats = n_axes, n_buttons, n_hats
        self._sdl: ctypes.CDLL | None = None
        self._device_index: int | None = None
        self._handle: int | None = None

    def __enter__(self) -> VirtualGamepad:
        pygame_host.acquire()
        self._sdl = _load_sdl()
        self.plug()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            self.unplug()
        finally:
            self._sdl = None
            pygame_host.release()

    @property
    def plugged(self) -> bool:
        return self._device_index is not None

    def _error(self, what: str) -> DeviceError:
        detail = self._sdl.SDL_GetError() if self._sdl is not None else b""
        return DeviceError(f"SDL virtual joystick: {what} failed: {detail.decode(errors='replace')}")

    def plug(self) -> None:
        if self.plugged:
            return
        sdl = self._sdl
        idx = sdl.SDL_JoystickAttachVirtual(
            SDL_JOYSTICK_TYPE_GAMECONTROLLER, self.n_axes, self.n_buttons, self.n_hats)
        if idx < 0:
            raise self._error("attach")
        handle = sdl.SDL_JoystickOpen(idx)
        if not handle:
            sdl.SDL_JoystickDetachVirtual(idx)
            raise self._error("open")
        self._device_index, self._handle = idx, handle
        # A game-controller type starts its triggers at -1: put every input at rest.
        for i in range(self.n_axes):
            self.set_axis(i, 0.0)

    def unplug(self) -> None:
        if not self.plugged:
            return
        sdl = self._sdl
        idx, handle = self._device_index, self._handle
        self._device_index, self._handle = None, None
        # Device indices shift as other joysticks come and go: find ours by instance id.
        instance = sdl.SDL_JoystickInstanceID(handle)
        for i in range(sdl.SDL_NumJoysticks()):
            if sdl.SDL_JoystickGetDeviceInstanceID(i) == instance:
                idx = i
                break
        sdl.SDL_JoystickClose(handle)
        if sdl.SDL_JoystickDetachVirtual(idx) < 0:
            raise self._error("detach")

    def _require(self) -> int:
        if self._handle is None:
            raise DeviceError("virtual gamepad is unplugged")
        return self._handle

    def set_axis(self, axis: int, value: float) -> None:
        raw = int(round(max(-1.0, min(1.0, value)) * 32767))
        if self._sdl.SDL_JoystickSetVirtualAxis(self._require(), axis, raw) < 0:
            raise self._error(f"set axis {axis}")

    def set_button(self, button: int, pressed: bool) -> None:
        if self._sdl.SDL_JoystickSetVirtualButton(self._require(), button, int(bool(pressed))) < 0:
            raise self._error(f"set button {button}")

    def set_hat(self, hat: int, value: tuple[int, int]) -> None:
        x, y = value
        bits = (_HAT_BITS[(x, 0)] if x else 0) | (_HAT_BITS[(0, y)] if y else 0)
        if self._sdl.SDL_JoystickSetVirtualHat(self._require(), hat, bits) < 0:
            raise self._error(f"set hat {hat}")
