"""Scan periods measured from stamps, per source (laser): the median of its recent steps.

One estimator for the tracker (how long a detection keeps a track "seen now", how many scans a
gap lost) and the pipeline (when a held scan may go on because no laser can still deliver an
earlier one), so that a configured nominal period is only the fallback."""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable

import numpy as np

STEPS = 9
"""A source's period is the median of its last this many stamp steps ..."""
MIN_STEPS = 2
"""... once it has this many."""
MAX_STEP_S = 1.0
"""A stamp step longer than this is a gap in the data, not a period; a source silent this
long while another still publishes has stopped, and its period no longer counts."""


class StampPeriods:
    """`add` each source's stamps as they come; `period`, `slowest` and `fastest` read them."""

    def __init__(self) -> None:
        self._last: dict[Hashable, float] = {}
        self._steps: dict[Hashable, deque[float]] = {}
        self._period: dict[Hashable, float] = {}
        self._newest = -np.inf  # the latest stamp of any source

    def add(self, source: Hashable, stamp: float) -> None:
        """One stamp of `source`; an earlier or equal one, or a gap, measures nothing."""
        last = self._last.get(source)
        if last is not None and 0.0 < stamp - last <= MAX_STEP_S:
            steps = self._steps.setdefault(source, deque(maxlen=STEPS))
            steps.append(stamp - last)
            if len(steps) >= MIN_STEPS:  # once per stamp, not per read
                self._period[source] = float(np.median(steps))
        if last is None or stamp > last:
            self._last[source] = stamp
        self._newest = max(self._newest, stamp)

    def period(self, source: Hashable) -> float | None:
        """The measured period of `source` (s), None until it has MIN_STEPS steps."""
        return self._period.get(source)

    def live(self) -> list[float]:
        """The measured periods of the sources still publishing: those heard within MAX_STEP_S
        of the newest stamp. A laser that stopped (unplugged, crashed) thus stops setting the
        slowest period once the others have gone on for a second without it, and counts again
        with its first stamp back. If no measured source is live (only a source without a
        period yet goes on), all measured periods count."""
        on = [p for s, p in self._period.items() if self._newest - self._last[s] <= MAX_STEP_S]
        return on or list(self._period.values())

    def slowest(self, default: float) -> float:
        """The longest period of the live sources (`live`), else `default`."""
        return max(self.live(), default=default)

    def fastest(self, default: float) -> float:
        """The shortest period of the live sources (`live`), else `default`."""
        return min(self.live(), default=default)
