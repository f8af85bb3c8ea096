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
"""A stamp step longer than this is a gap in the data, not a period."""


class StampPeriods:
    """`add` each source's stamps as they come; `period`, `slowest` and `fastest` read them."""

    def __init__(self) -> None:
        self._last: dict[Hashable, float] = {}
        self._steps: dict[Hashable, deque[float]] = {}
        self._period: dict[Hashable, float] = {}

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

    def period(self, source: Hashable) -> float | None:
        """The measured period of `source` (s), None until it has MIN_STEPS steps."""
        return self._period.get(source)

    def slowest(self, default: float) -> float:
        """The longest measured period, else `default`."""
        return max(self._period.values(), default=default)

    def fastest(self, default: float) -> float:
        """The shortest measured period, else `default`."""
        return min(self._period.values(), default=default)
