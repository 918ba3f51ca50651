"""The recording's native allocator: give freed memory back to the system at once.

rerun-sdk's native library (``rerun_bindings``) allocates with mimalloc, linked into it. By
default mimalloc keeps freed pages committed for a while before it purges them, so each burst
of the recording's work (a send that falls behind, a flush) leaves the daemon's resident memory
at a new high-water mark. Measured on a 1 kHz teacher soak (120 s to 470 s of a recording sim
daemon, ``/proc/PID/smaps``): with the default the mimalloc arenas grew by 0.32 MB and mimalloc's
committed peak was 30 MiB; with a purge delay of 0 the arenas did not grow and the peak was
14 MiB, at no cost to the tick (period error p99 0.25 ms against 0.40 ms, no overrun).

mimalloc reads its options from the environment when the library loads, so the setting is made
just before the first ``import rerun`` of the process (``robot_side.recording.logger``); once the library
is loaded it can no longer change, and the summary says so. A ``MIMALLOC_PURGE_DELAY`` already in
the environment wins (the person running the daemon chose it).
"""

from __future__ import annotations

import logging
import os
import sys

log = logging.getLogger(__name__)

PURGE_DELAY_ENV = "MIMALLOC_PURGE_DELAY"
NATIVE_MODULE = "rerun_bindings"
DEFAULT_PURGE_DELAY = -1  # the config value meaning "mimalloc's own default"


def set_purge_delay(purge_delay_ms: int) -> dict[str, object]:
    """Ask mimalloc to purge freed memory after ``purge_delay_ms`` (-1: leave its default).

    Returns what is in effect, for the session summary: ``{"purge_delay_ms": value or None,
    "source": "config" | "environment" | "default" | "too late"}`` ("too late": Rerun's library
    was loaded before this call, so the setting could not apply).
    """
    if PURGE_DELAY_ENV in os.environ:
        return {"purge_delay_ms": _as_int(os.environ[PURGE_DELAY_ENV]), "source": "environment"}
    if purge_delay_ms == DEFAULT_PURGE_DELAY:
        return {"purge_delay_ms": None, "source": "default"}
    if NATIVE_MODULE in sys.modules:
        log.warning("[log] allocator_purge_delay_ms = %d not applied: Rerun's native library was loaded "
                    "before the recording opened", purge_delay_ms)
        return {"purge_delay_ms": None, "source": "too late"}
    os.environ[PURGE_DELAY_ENV] = str(purge_delay_ms)
    return {"purge_delay_ms": purge_delay_ms, "source": "config"}


def _as_int(text: str) -> int | None:
    try:
        return int(text)
    except ValueError:
        return None
