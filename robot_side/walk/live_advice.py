"""Advice taken while the robot walks (A-OPI, thesis fig. 4.4): each revised cycle played and saved."""

from __future__ import annotations

import logging
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robot_side.config import AdviceConfig
from robot_side.link import wire
from robot_side.walk.advice_gate import AdviceGate
from robot_side.walk.cycle import WalkCycle

if TYPE_CHECKING:
    from robot_side.link.intake import IntakeReading
    from robot_side.safety.emergency_stop import StopState
    from robot_side.walk.controller import MCWalkController

log = logging.getLogger(__name__)


class LiveAdvice:
    """The teacher's advice operators, through the advice gate, revising the controller's walk cycle.

    Each revised cycle is saved beside the recording (``<stem>.advised-<n>.npz``) by one saver
    thread, in order; ``taken`` holds one record per operator applied (``"cycle"``: its file, once saved).
    """

    def __init__(self, config: AdviceConfig, controller: MCWalkController, *, record_path: Path | None) -> None:
        self.gate = AdviceGate(config)
        self.controller = controller
        self.record_path = record_path
        self.taken: list[dict[str, Any]] = []
        self.rejected = 0
        self.save_failures = 0
        # Writing a file is no work for the 50 Hz tick: one thread saves each revised cycle, in order.
        self._saver = ThreadPoolExecutor(max_workers=1, thread_name_prefix="mrmc-cycle-save")
        self._pending_saves: list[Future[None]] = []

    def take(self, reading: IntakeReading, stop: StopState, tick: int) -> None:
        """Every advice command of this tick's intake reading, in order."""
        for command in reading.commands:
            if command.command == wire.TeacherCommandKind.ADVICE:
                self._take_one(command, reading, stop, tick)

    def _take_one(self, command: wire.TeacherCommand, reading: IntakeReading, stop: StopState, tick: int) -> None:
        """Apply a teacher's advice operator to the walk cycle being played (thesis fig. 4.4),
        if the advice gate allows it (lease holder, deadman held, rate, bounds)."""
        now = reading.t_mono_ns
        op, reason = self.gate.judge(command, lease_holder=reading.lease_holder, deadman=reading.deadman,
                                     now_ns=now, stopped=stop.holding)
        if op is None:
            self.rejected += 1
            if self.rejected == 1 or self.rejected % 100 == 0:
                log.warning("advice from sender %08x refused (%s; %d refused so far)", command.sender_id, reason,
                            self.rejected)
            return
        cycle = op.apply(self.controller.cycle)
        if not self.gate.check_cycle(cycle):
            self.rejected += 1
            log.warning("advice %s(%s) from sender %08x refused: the revised cycle is non-finite or outside "
                        "the joint limits", op.name, op.args(), command.sender_id)
            return
        self.gate.commit(op, now)
        # The walk goes on from the same phase of the revised cycle.
        self.controller.revise_cycle(cycle)
        record: dict[str, Any] = {"tick": tick, "operator": op.name, "args": op.args(),
                                  "sender_id": command.sender_id}
        if self.record_path is not None:
            path = self.record_path.with_name(f"{self.record_path.stem}.advised-{len(self.taken) + 1}.npz")
            self._pending_saves.append(self._saver.submit(self._save_cycle, cycle, path, record))
        self.taken.append(record)
        log.info("advice at tick %d: %s(%s)", tick, op.name, op.args())

    def _save_cycle(self, cycle: WalkCycle, path: Path, record: dict[str, Any]) -> None:
        """The saver thread's job: the revised cycle beside the .rrd; ``record["cycle"]`` once saved."""
        try:
            cycle.save(path)
        except (OSError, ValueError) as exc:
            # The walk goes on with the revised cycle; only its file is missing.
            self.save_failures += 1  # written by this thread only
            log.error("advice at tick %d: cannot save the revised cycle to %s: %s (%d failed saves)",
                      record["tick"], path, exc, self.save_failures)
            return
        record["cycle"] = str(path)
        log.info("advice at tick %d: cycle saved to %s", record["tick"], path)

    def wait_saved(self) -> None:
        """Every revised cycle saved (or its failure counted): before the run is reported."""
        for pending in self._pending_saves:
            pending.result()
        self._pending_saves.clear()

    def close(self) -> None:
        """The saver thread ends once the saves asked of it are done."""
        self._saver.shutdown(wait=True)
