"""The LoLA bridge's shared memory: targets from the daemon, sensors and state from the bridge.

One small file mapped by both processes (in ``/dev/shm`` where there is one): no call, no
queue and no lock can make the bridge wait for the daemon or the daemon for the bridge.
Each block is guarded by a sequence counter (a seqlock): the one writer makes the counter
odd, writes, makes it even; a reader copies and retries if the counter was odd or moved.
Aligned 8-byte stores are atomic on the robot's x86 CPU and on this machine, and CPython
issues them in program order. The bridge unlinks the file once it has mapped it, so
nothing is left behind however either process ends.

Why shared memory and not a pipe: a pipe's reader must drain it (a stalled daemon would
fill the bridge's pipe, a blocked write would stall the bridge), while here each side only
ever reads the newest values. Its cost per read or write is measured by ``mrmc bench lola``.
"""

from __future__ import annotations

import mmap
import os
import tempfile
import time
from dataclasses import dataclass

import numpy as np

from robot_side.endpoints.lola.messages import SENSOR_LENGTHS
from robot_side.nao_model.body import BODY_JOINT_NAMES

_N = len(BODY_JOINT_NAMES)
MAGIC = 0x4C4F4C41  # "LOLA"

# Bridge states.
STARTING, DRIVING, RESTING, RESTED, GONE = range(5)
STATE_NAMES = ("starting", "driving", "resting", "rested", "gone")
# Why the bridge rests (or is gone).
CAUSE_NONE, CAUSE_REQUESTED, CAUSE_STALLED, CAUSE_LOST, CAUSE_PROTOCOL = range(5)
CAUSE_NAMES = ("none", "requested", "stalled", "lost", "protocol")
# Requests from the daemon.
REQUEST_NONE, REQUEST_REST, REQUEST_QUIT = range(3)

# int64 header slots.
_H_MAGIC, _H_TARGET_SEQ, _H_SENSOR_SEQ, _H_STATE, _H_CAUSE, _H_REQUEST, _H_BRIDGE_NS, _H_FRAMES, \
    _H_LATE, _H_MALFORMED, _H_STATE_NS, _H_MSG_LEN = range(12)
_HEADER = 16
_MESSAGE_BYTES = 512
# float64 target block: t_ns, count, armed (the daemon's ticks have begun), position (26), stiffness (26).
_TARGET = 3 + 2 * _N
# float64 sensor block: t_ns, frame number, then the sensor map's values in SENSOR_LENGTHS order.
_SENSOR_KEYS = tuple(SENSOR_LENGTHS)
_SENSOR_SLICES: dict[str, slice] = {}
_o = 2
for _k in _SENSOR_KEYS:
    _SENSOR_SLICES[_k] = slice(_o, _o + SENSOR_LENGTHS[_k])
    _o += SENSOR_LENGTHS[_k]
_SENSOR = _o
SIZE_BYTES = 8 * (_HEADER + _TARGET + _SENSOR) + _MESSAGE_BYTES
# A read retries this often while the writer is mid-write (a write takes microseconds).
_READ_TRIES = 1000


@dataclass(frozen=True)
class Targets:
    """The daemon's newest command: when it was written, its number, positions and stiffnesses (body order)."""

    t_ns: int
    count: int
    position_rad: np.ndarray
    stiffness: np.ndarray
    armed: bool = True


@dataclass(frozen=True)
class Sensors:
    """The bridge's newest sensor map (LoLA order per key) and when it was received."""

    t_ns: int
    frame: int
    values: dict[str, np.ndarray]


class LolaLink:
    """One mapping of the shared file; :meth:`create` (daemon side) or :meth:`attach` (bridge side)."""

    def __init__(self, path: str, mm: mmap.mmap) -> None:
        self.path = path
        self._mm = mm
        self.header = np.ndarray((_HEADER,), dtype=np.int64, buffer=mm, offset=0)
        self._target = np.ndarray((_TARGET,), dtype=np.float64, buffer=mm, offset=8 * _HEADER)
        self._sensor = np.ndarray((_SENSOR,), dtype=np.float64, buffer=mm, offset=8 * (_HEADER + _TARGET))
        self._message_offset = 8 * (_HEADER + _TARGET + _SENSOR)

    @classmethod
    def create(cls) -> LolaLink:
        shm = "/dev/shm" if os.path.isdir("/dev/shm") else None
        fd, path = tempfile.mkstemp(prefix="mrmc-lola-", dir=shm)
        try:
            os.ftruncate(fd, SIZE_BYTES)
            mm = mmap.mmap(fd, SIZE_BYTES)
        finally:
            os.close(fd)
        link = cls(path, mm)
        link.header[_H_MAGIC] = MAGIC
        return link

    @classmethod
    def attach(cls, path: str, *, unlink: bool = True) -> LolaLink:
        fd = os.open(path, os.O_RDWR)
        try:
            if os.fstat(fd).st_size != SIZE_BYTES:
                raise ValueError(f"{path}: not a LoLA link ({os.fstat(fd).st_size} bytes, expected {SIZE_BYTES})")
            mm = mmap.mmap(fd, SIZE_BYTES)
        finally:
            os.close(fd)
        link = cls(path, mm)
        if int(link.header[_H_MAGIC]) != MAGIC:
            raise ValueError(f"{path}: not a LoLA link (bad magic)")
        if unlink:
            # Both sides hold the mapping now; the name is no longer needed.
            try:
                os.unlink(path)
            except FileNotFoundError:
                pass
        return link

    def remove(self) -> None:
        try:
            os.unlink(self.path)
        except FileNotFoundError:
            pass

    # -- the daemon writes targets, the bridge reads them ----------------------------
    def write_targets(self, position_rad: np.ndarray, stiffness: np.ndarray, *, armed: bool = True) -> None:
        h, b = self.header, self._target
        count = int(b[1]) + 1
        h[_H_TARGET_SEQ] += 1
        b[0] = time.monotonic_ns()
        b[1] = count
        b[2] = 1.0 if armed else 0.0
        b[3:3 + _N] = position_rad
        b[3 + _N:] = stiffness
        h[_H_TARGET_SEQ] += 1

    def _read(self, seq_slot: int, block: np.ndarray) -> tuple[int, np.ndarray | None]:
        # Bounded: a writer stopped (or preempted on one core) mid-write must not hang the reader.
        h = self.header
        for _ in range(_READ_TRIES):
            s1 = int(h[seq_slot])
            if s1 & 1:
                continue
            copy = block.copy()
            if int(h[seq_slot]) == s1:
                return s1, copy
        return -1, None

    def read_targets(self) -> Targets | None:
        """The newest targets; None before the first, or while the writer is mid-write (try again next frame)."""
        s1, copy = self._read(_H_TARGET_SEQ, self._target)
        if copy is None or s1 == 0:
            return None
        return Targets(int(copy[0]), int(copy[1]), copy[3:3 + _N], copy[3 + _N:], bool(copy[2]))

    # -- the bridge writes sensors and its state, the daemon reads them --------------
    def write_sensors(self, t_ns: int, frame: int, values: dict[str, np.ndarray]) -> None:
        h, b = self.header, self._sensor
        h[_H_SENSOR_SEQ] += 1
        b[0] = t_ns
        b[1] = frame
        for key, sl in _SENSOR_SLICES.items():
            b[sl] = values[key]
        h[_H_SENSOR_SEQ] += 1

    def read_sensors(self) -> Sensors | None:
        """The newest sensor map; None before the first, or while the bridge is mid-write."""
        s1, copy = self._read(_H_SENSOR_SEQ, self._sensor)
        if copy is None or s1 == 0:
            return None
        return Sensors(int(copy[0]), int(copy[1]), {k: copy[sl] for k, sl in _SENSOR_SLICES.items()})

    def set_state(self, state: int, cause: int = CAUSE_NONE, message: str = "") -> None:
        """The bridge's state; the message is written before the state, so a reader that sees the state sees it."""
        if message:
            raw = message.encode("utf-8", "replace")[:_MESSAGE_BYTES]
            self._mm[self._message_offset:self._message_offset + len(raw)] = raw
            self.header[_H_MSG_LEN] = len(raw)
        self.header[_H_CAUSE] = cause
        self.header[_H_STATE_NS] = time.monotonic_ns()
        self.header[_H_STATE] = state

    @property
    def state(self) -> int:
        return int(self.header[_H_STATE])

    @property
    def cause(self) -> int:
        return int(self.header[_H_CAUSE])

    @property
    def state_t_ns(self) -> int:
        return int(self.header[_H_STATE_NS])

    @property
    def message(self) -> str:
        n = int(self.header[_H_MSG_LEN])
        return bytes(self._mm[self._message_offset:self._message_offset + n]).decode("utf-8", "replace")

    def beat(self, frames: int, late: int, malformed: int) -> None:
        """The bridge's heartbeat and counters (one store each; read individually)."""
        h = self.header
        h[_H_FRAMES] = frames
        h[_H_LATE] = late
        h[_H_MALFORMED] = malformed
        h[_H_BRIDGE_NS] = time.monotonic_ns()

    @property
    def bridge_t_ns(self) -> int:
        return int(self.header[_H_BRIDGE_NS])

    def counters(self) -> dict[str, int]:
        h = self.header
        return {"frames": int(h[_H_FRAMES]), "late_answers": int(h[_H_LATE]), "malformed": int(h[_H_MALFORMED])}

    def request(self, what: int) -> None:
        self.header[_H_REQUEST] = what

    @property
    def requested(self) -> int:
        return int(self.header[_H_REQUEST])

