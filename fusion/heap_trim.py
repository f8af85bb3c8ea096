"""Give the C heap's free pages back to the OS now and then (glibc's `malloc_trim`).

Every scan allocates and frees NumPy and PyTorch buffers of varying sizes. glibc keeps freed
pages in its arenas, so a long-running process's resident memory climbs in steps to the
high-water mark of its busiest scans and stays there, which a memory watchdog cannot tell from
a leak (the detector alone over 1,200 simulated 450-beam scans, not warmed up
(`Detector.warm_up`): 311 -> 371 MiB; with a trim after each scan, 311 -> 320 MiB). A trim
takes about 2 ms here, so `drow-node` does it at most once per period, between scans (or when
overdue). Where the C library has no `malloc_trim` (musl, macOS) it does nothing.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import time
from typing import Callable

log = logging.getLogger(__name__)


def _malloc_trim() -> Callable[[int], int] | None:
    name = ctypes.util.find_library("c")
    try:
        fn = getattr(ctypes.CDLL(name), "malloc_trim")
    except (OSError, AttributeError, TypeError):
        return None
    fn.argtypes, fn.restype = [ctypes.c_size_t], ctypes.c_int
    return fn


OVERDUE_PERIODS = 5.0
"""A trim this many periods late happens even while work waits."""


class HeapTrimmer:
    """`maybe_trim()` trims the heap when `period_s` has passed since the last trim (0: never)."""

    def __init__(self, period_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not period_s >= 0.0:
            raise ValueError(f"heap trim period must be >= 0 s, got {period_s}")
        self.period_s, self._clock = float(period_s), clock
        self._trim = _malloc_trim() if period_s > 0 else None
        if period_s > 0 and self._trim is None:
            log.info("this C library has no malloc_trim: the heap is not trimmed")
        self._last = clock()
        self.trims = 0

    @property
    def active(self) -> bool:
        return self._trim is not None

    def maybe_trim(self, idle: bool = True) -> bool:
        """Trim if due and `idle` (no work waiting), or if overdue by OVERDUE_PERIODS periods
        whatever the work (an overloaded node, whose memory churns most, still trims); True
        when it trimmed."""
        if self._trim is None:
            return False
        now = self._clock()
        since = now - self._last
        if since < self.period_s or (not idle and since < OVERDUE_PERIODS * self.period_s):
            return False
        self._trim(0)  # ctypes drops the GIL meanwhile: other threads go on
        self._last, self.trims = now, self.trims + 1
        return True
