"""A scan stamped far ahead of its laser's scans: held until the laser's next scan says why.

A laser's stamps go on from its last one by about a period. A step forward of more than
`AHEAD_S` is either a gap in the data (the laser or the log stopped; the clock jumped forward),
after which the stamps go on from there, or one wrong stamp (a driver fault, a corrupt log),
after which they come back. Let into the pipeline, a wrong stamp far ahead moves the reorder
window's time with it: live, where odometry arrives after its scans, every later scan stops
waiting for its odometry and is dropped as `no_odometry`, and the tracker refuses them as older
than its time until `drow_track.clock.BACK_JUMP_AFTER` of them mean a restart. So the
pipeline holds such a scan aside (not yet scan-matched, not yet in the reorder buffer) until
the same laser's next scan: stamped more than `AHEAD_S` before it, the stamps came back and
the held one had a wrong stamp: it is dropped (`stamp_ahead`); else the laser went on from
there (a gap; a laser slower than one scan per `AHEAD_S`; two gaps in a row) and it goes on.
The cost of a real gap is one scan period of latency for its first scan (for a laser slower
than 1 Hz, every scan's). A laser's first scan has nothing to be compared with and always goes
on, as does the first after a restart of the time line (`restart`).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from dataclasses import dataclass
from typing import Generic, TypeVar

from drow_track.periods import MAX_STEP_S

AHEAD_S = MAX_STEP_S
"""A step forward longer than this (s) from a laser's newest stamp holds its scan: the step
`drow_track.periods` takes for a gap in the data, not a period."""

T = TypeVar("T")


@dataclass(frozen=True)
class Refused(Generic[T]):
    """A held item the next one showed to be stamped wrongly: `stamp`, ahead of `newest` (the
    laser's newest stamp before it; -inf after a `restart`) and of `next_stamp` (its next one)."""

    item: T
    stamp: float
    newest: float
    next_stamp: float


class StampAhead(Generic[T]):
    """Per source (laser), its newest stamp and at most one held item stamped far ahead."""

    def __init__(self, ahead_s: float = AHEAD_S) -> None:
        if not ahead_s > 0:
            raise ValueError(f"ahead_s must be > 0, got {ahead_s}")
        self.ahead_s = ahead_s
        self._newest: dict[Hashable, float] = {}
        self._held: dict[Hashable, tuple[float, T]] = {}

    def offer(self, source: Hashable, stamp: float, item: T) -> tuple[list[T], Refused[T] | None]:
        """One item of `source` at `stamp`: (the items that go on now, in arrival order; the held
        item it refuted, or None). The first item of a source always goes on."""
        out: list[T] = []
        refused: Refused[T] | None = None
        newest = self._newest.get(source, -math.inf)
        held = self._held.pop(source, None)
        if held is not None:
            h_stamp, h_item = held
            if stamp < h_stamp - self.ahead_s:  # the stamps came back: the held one was wrong
                refused = Refused(h_item, h_stamp, newest, stamp)
            else:  # they went on from there
                out.append(h_item)
                newest = max(newest, h_stamp)
        if math.isfinite(newest) and stamp > newest + self.ahead_s:
            self._held[source] = (stamp, item)
        else:
            out.append(item)
            newest = max(newest, stamp)
        self._newest[source] = newest
        return out, refused

    def release(self) -> list[tuple[Hashable, T]]:
        """Every held item, as (source, item), in stamp order: the end of a log, where no next
        scan can say it was wrong."""
        held = sorted(self._held.items(), key=lambda kv: kv[1][0])
        self._held.clear()
        for source, (stamp, _) in held:
            self._newest[source] = max(self._newest.get(source, -math.inf), stamp)
        return [(source, item) for source, (_, item) in held]

    def restart(self) -> None:
        """Forget the newest stamps (the clock went back: the old line's stamps mean nothing);
        held items still wait for their laser's next scan."""
        self._newest.clear()

    @property
    def n_held(self) -> int:
        return len(self._held)
