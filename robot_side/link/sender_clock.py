"""A sample's age from its sender's clock: a per-sender clock-offset estimate.

A sample carries ``t_send_mono_ns`` on the sender's monotonic clock, which the robot cannot
compare with its own. What it can see is ``d = t_seen - t_send`` (robot time when it saw the
sample minus sender time): the clock offset plus that sample's delay. The smallest ``d`` seen
from a sender is its offset plus the shortest delivery, so

    offset   = min over the sender's samples of d          (one estimate per sender)
    age(now) = now - (t_send + offset)                     (how long since it "could" have arrived)

and a sample whose age on arrival exceeds the staleness timeout was held up in the network:
it is ``late`` and never applied, however fresh the moment it was drained may look. A burst
delivered after a stalled link has large ages (its oldest samples the stall's length); only
the samples sent within the timeout of the delivery survive.

Drift: the minimum is relaxed upward by ``relax_ppm`` of the elapsed time (more than any
crystal's drift), so a sender whose clock runs slow is tracked rather than judged ever later.

Restarts and clock jumps:

* a sender clock that jumps forward (or a faster path) makes ``d`` smaller: the minimum takes
  it at once;
* a restarted sender (the intake sees its sequence restart, or it comes with a new sender
  id, as every ``mrmc teleop`` process does) starts a new estimate (:meth:`SenderClock.reset`);
* a sender clock that jumps backward makes every sample look late. A delayed burst never
  looks like that for long (the samples sent after the stall arrive on time), so when every
  sample of a sender has been late for ``resync_ms`` the estimate starts over from the newest
  samples (counted as a resync). Meanwhile nothing of that sender is applied: the safe side.
  A link whose delay steps up by more than the timeout and stays there is, seen one-way,
  indistinguishable from such a jump; after ``resync_ms`` its samples count as fresh again.
"""

from __future__ import annotations

from dataclasses import dataclass

_NS_PER_MS = 1_000_000


@dataclass
class SenderClock:
    """One sender's clock-offset estimate (robot time minus sender time, ns)."""

    relax_ppm: float = 100.0
    resync_ms: float = 1000.0
    offset_ns: int | None = None
    _updated_ns: int = 0
    _late_since_ns: int | None = None
    resyncs: int = 0

    def reset(self) -> None:
        self.offset_ns = None
        self._late_since_ns = None

    def _relaxed(self, now_ns: int) -> int:
        assert self.offset_ns is not None
        return self.offset_ns + int(max(0, now_ns - self._updated_ns) * self.relax_ppm * 1e-6)

    def observe(self, d_min_ns: int, now_ns: int, *, late_after_ns: int) -> None:
        """Take one drain's smallest ``t_seen - t_send`` of this sender."""
        if self.offset_ns is None:
            self.offset_ns, self._updated_ns = d_min_ns, now_ns
            return
        relaxed = self._relaxed(now_ns)
        if d_min_ns - relaxed > late_after_ns:
            # Even this drain's best sample is late.
            if self._late_since_ns is None:
                self._late_since_ns = now_ns
            elif now_ns - self._late_since_ns >= self.resync_ms * _NS_PER_MS:
                self.offset_ns, self._updated_ns = d_min_ns, now_ns
                self._late_since_ns = None
                self.resyncs += 1
                return
        else:
            self._late_since_ns = None
        self.offset_ns, self._updated_ns = min(relaxed, d_min_ns), now_ns

    def age_ns(self, t_send_ns: int, now_ns: int) -> int:
        """The sample's age at ``now_ns`` (robot clock); needs one :meth:`observe` first."""
        assert self.offset_ns is not None, "observe() before age_ns()"
        return now_ns - (t_send_ns + self._relaxed(now_ns))

    def arrival_ns(self, t_send_ns: int, now_ns: int) -> int:
        """The sample's estimated arrival on the robot's clock (``now - age``)."""
        return now_ns - self.age_ns(t_send_ns, now_ns)
