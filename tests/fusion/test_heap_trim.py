"""fusion.heap_trim: the node's periodic malloc_trim gives freed heap pages back and keeps time."""

import os
import sys
from pathlib import Path

import pytest

from fusion.heap_trim import HeapTrimmer, _malloc_trim

glibc = pytest.mark.skipif(_malloc_trim() is None or not sys.platform.startswith("linux")
                           or "malloc" in os.environ.get("LD_PRELOAD", ""),
                           reason="needs glibc's own allocator (no LD_PRELOADed jemalloc or "
                                  "tcmalloc), its malloc_trim and /proc (Linux)")


def _rss_mib() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc/self/status")


@glibc
def test_a_trim_gives_back_the_pages_of_freed_small_buffers():
    """160 MiB of 4-kB heap chunks, all but every 200th freed: glibc keeps the pages (RSS stays
    up) until the trim returns them."""
    bufs = [bytearray(4000) for _ in range(40_000)]
    keep = bufs[::200]
    del bufs
    before = _rss_mib()
    clock = iter([0.0, 5.0]).__next__
    trimmer = HeapTrimmer(1.0, clock=clock)
    assert trimmer.active and trimmer.maybe_trim() and trimmer.trims == 1
    assert _rss_mib() < before - 100.0
    assert len(keep) == 200


def test_trims_at_most_once_per_period():
    now = [0.0]
    trimmer = HeapTrimmer(1.0, clock=lambda: now[0])
    if not trimmer.active:
        pytest.skip("this C library has no malloc_trim")
    done = []
    for t in (0.2, 0.9, 1.0, 1.5, 1.99, 2.0, 2.5, 3.1):
        now[0] = t
        done.append(trimmer.maybe_trim())
    assert done == [False, False, True, False, False, True, False, True]
    assert trimmer.trims == 3


def test_with_work_waiting_only_an_overdue_trim_happens():
    from fusion.heap_trim import OVERDUE_PERIODS

    now = [0.0]
    trimmer = HeapTrimmer(1.0, clock=lambda: now[0])
    if not trimmer.active:
        pytest.skip("this C library has no malloc_trim")
    now[0] = 1.5
    assert not trimmer.maybe_trim(idle=False)         # due, but a scan waits
    now[0] = OVERDUE_PERIODS - 0.01
    assert not trimmer.maybe_trim(idle=False)
    now[0] = OVERDUE_PERIODS
    assert trimmer.maybe_trim(idle=False) and trimmer.trims == 1   # overdue: trimmed anyway


def test_period_zero_never_trims_and_bad_periods_are_refused():
    trimmer = HeapTrimmer(0.0, clock=lambda: 1e9)
    assert not trimmer.active and not trimmer.maybe_trim() and trimmer.trims == 0
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="heap trim period"):
            HeapTrimmer(bad)
