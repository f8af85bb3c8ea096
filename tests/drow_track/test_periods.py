"""drow_track.periods: per-source scan periods from stamps, hand-worked."""

import pytest

from drow_track.periods import MAX_STEP_S, MIN_STEPS, STEPS, StampPeriods


def test_a_period_is_the_median_of_the_last_steps_once_there_are_enough():
    assert MIN_STEPS == 2
    p = StampPeriods()
    for t, want in ((0.0, None), (0.1, None), (0.25, 0.125), (0.35, 0.1)):
        p.add("a", t)  # steps 0.1, 0.15, 0.1: medians 0.125 (of two), then 0.1
        assert p.period("a") == (None if want is None else pytest.approx(want))


def test_gaps_repeats_and_stamps_going_back_measure_nothing_and_old_steps_drop_out():
    p = StampPeriods()
    for t in (0.0, 0.1, 0.2, 0.2, 0.15, 0.2 + MAX_STEP_S + 0.5, 0.2 + MAX_STEP_S + 0.6):
        p.add("a", t)
    assert p.period("a") == pytest.approx(0.1)  # only the 0.1-s steps count
    t = 10.0
    for _ in range(STEPS):  # STEPS steps of 0.2 s push every 0.1-s step out
        t += 0.2
        p.add("a", t)
    assert p.period("a") == pytest.approx(0.2)


def test_slowest_and_fastest_over_the_measured_sources_else_the_default():
    p = StampPeriods()
    assert p.slowest(0.077) == p.fastest(0.077) == 0.077
    for k in range(4):
        p.add("fast", 0.05 * k)
        p.add("slow", 0.2 * k)
        p.add("once", 0.0)  # never a step
    assert p.slowest(0.077) == pytest.approx(0.2) and p.fastest(0.077) == pytest.approx(0.05)
    assert p.period("once") is None


def test_a_source_that_stops_publishing_stops_setting_the_slowest_and_fastest_period():
    p = StampPeriods()
    for k in range(5):  # a 13-Hz and a 5-Hz laser: slowest 0.2 s
        p.add("fast", 0.077 * k)
        p.add("slow", 0.2 * k)
    assert p.slowest(0.1) == pytest.approx(0.2)
    t, last_slow = 0.077 * 4, 0.8
    while t < last_slow + MAX_STEP_S - 0.077:  # the slow one is silent, but not yet a second
        t += 0.077
        p.add("fast", t)
    assert p.slowest(0.1) == pytest.approx(0.2)
    t += 0.2  # now more than MAX_STEP_S: it has stopped
    p.add("fast", t)
    assert p.slowest(0.1) == p.fastest(0.1) == pytest.approx(0.077)
    p.add("slow", t + 0.01)  # it is back: its period counts again at once
    assert p.slowest(0.1) == pytest.approx(0.2)


def test_after_a_pause_of_every_source_each_counts_again_as_it_returns():
    p = StampPeriods()
    for k in range(5):
        p.add("fast", 0.077 * k)
        p.add("slow", 0.2 * k)
    p.add("fast", 30.0)  # a long gap: both were silent, the first back is live
    assert p.slowest(0.1) == pytest.approx(0.077)  # only the one heard since counts ...
    p.add("slow", 30.1)
    assert p.slowest(0.1) == pytest.approx(0.2)  # ... until the other is back
    p2 = StampPeriods()
    for k in range(5):
        p2.add("a", 0.1 * k)
    p2.add("new", 30.0)  # ... but a source without a period yet is no reason to drop them
    assert p2.slowest(0.05) == pytest.approx(0.1)


def test_a_fast_source_that_stops_stops_setting_the_tracker_gap_period():
    """The fast laser stops: a second later the slow one's 0.2-s steps are no longer read as
    gaps of lost fast scans (before, every one of its steps counted two misses)."""
    from drow_track.config import TrackerConfig
    from drow_track.tracker import Tracker

    trk = Tracker(TrackerConfig())
    t = 0.0
    for k in range(6):  # a 13-Hz and a 5-Hz laser
        trk.step(0.2 * k, [], source="slow")
        while t < 0.2 * k + 0.19:
            t += 0.077
            trk.step(t, [], source="fast")
    assert trk.gap_period() == pytest.approx(0.077)
    last_fast = t
    k = 6
    while 0.2 * k < last_fast + MAX_STEP_S + 0.2:  # only the slow laser, for over a second
        trk.step(0.2 * k, [], source="slow")
        k += 1
    assert trk.gap_period() == pytest.approx(0.2) and trk.scan_period() == pytest.approx(0.2)
