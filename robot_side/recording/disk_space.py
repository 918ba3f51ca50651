"""Free space on a recording's disk, checked before and while recording.

A full disk must not crash the robot loop (DESIGN.md "Trust and failure"): below
``warn_free_mb`` a warning is logged once; below ``min_free_mb`` the recording is stopped
cleanly (``robot_side.recording.logger.TickLogger.stop_recording``), keeping everything written so
far, and the daemon goes on driving the robot. The check is a ``statvfs`` call, made at most
every ``interval_s``.
"""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger(__name__)


def free_mb(path: Path) -> float:
    """Free space (MB, 1e6 bytes) available to this user on the filesystem holding ``path``."""
    probe = path if path.exists() else path.parent
    return shutil.disk_usage(probe).free / 1e6


@dataclass
class DiskSpaceCheck:
    """Says when a recording at ``path`` must stop for lack of space (see the module docstring)."""

    path: Path
    min_free_mb: float
    warn_free_mb: float
    interval_s: float = 2.0
    _next_s: float = 0.0
    _warned: bool = False

    def check(self, now_s: float) -> str | None:
        """None while there is room; else why the recording must stop. Rate-limited to ``interval_s``."""
        if now_s < self._next_s:
            return None
        self._next_s = now_s + self.interval_s
        try:
            free = free_mb(self.path)
        except OSError as exc:
            return f"cannot check the free space of {self.path.parent}: {exc}"
        if free < self.min_free_mb:
            return f"{free:.0f} MB free on the disk of {self.path} (< [log] min_free_disk_mb = {self.min_free_mb:g})"
        if free < self.warn_free_mb and not self._warned:
            self._warned = True
            log.warning("only %.0f MB free on the disk of %s; the recording stops below %g MB",
                        free, self.path, self.min_free_mb)
        return None
