"""drow_track.clock: a run of scans older than the tracker's time means the clock went back."""

import pytest

from drow_track.clock import BACK_JUMP_AFTER, BackJump
from drow_track.tracker import Tracker
from drow_track.types import Detection, TrackStatus
from tests.drow_track.helpers import steady

PROBS = {"wheelchair": 0.1, "walker": 0.1, "person": 0.8}


def test_a_jump_needs_the_streak_unbroken_and_increasing():
    b = BackJump(after=3)
    assert not b.refused(1.0) and not b.refused(2.0)
    assert not b.refused(1.5)  # not increasing: the streak starts again at 1.5
    assert not b.refused(2.5) and b.refused(3.0)
    assert not b.refused(4.0)  # cleared after a jump
    b.clear()
    assert not b.refused(5.0) and not b.refused(6.0)
    with pytest.raises(ValueError):
        BackJump(after=0)


def test_one_stamp_far_ahead_costs_a_streak_not_the_rest_of_the_log():
    trk = Tracker(steady())
    period = 0.077
    ids = set()
    for k in range(60):
        stamp = k * period + (1e6 if k == 10 else 0.0)
        tracks = trk.step(stamp, [Detection(2.0 + 0.05 * k, 0.0, 0.9, dict(PROBS))])
        ids |= {t.id for t in tracks}
    # scans 11 .. 11 + BACK_JUMP_AFTER - 2 were refused; the last of the run starts again
    assert trk.out_of_order == BACK_JUMP_AFTER - 1 and trk.clock_resets == 1
    assert trk.stamp == pytest.approx(59 * period)
    (t,) = tracks
    assert t.status == TrackStatus.CONFIRMED
    assert ids == {1, 2} and t.id == 2  # the old track is gone, its id never given again


def test_interleaved_out_of_order_scans_are_no_jump():
    trk = Tracker(steady())
    for k in range(200):  # every other scan a little late: refused one at a time
        trk.step(k * 0.1 - (0.15 if k % 2 else 0.0), [])
    assert trk.clock_resets == 0 and trk.out_of_order == 100


def test_lasers_that_share_stamps_still_make_one_streak():
    """Two sources at the same stamps refuse each stamp twice: not a break in the streak."""
    b = BackJump(after=4)
    assert not b.refused(1.0) and not b.refused(1.0) and not b.refused(2.0)
    assert b.refused(2.0)
    trk = Tracker(steady())
    for k in range(100):
        stamp = k * 0.1 + (1e6 if k == 10 else 0.0)
        for source in ("a", "b"):
            trk.step(stamp, [], source=source)
    assert trk.clock_resets == 1
    assert trk.stamp == pytest.approx(9.9)


def test_restart_keeps_ids_unique():
    trk = Tracker(steady())
    for k in range(5):
        tracks = trk.step(k * 0.077, [Detection(2.0, 0.0, 0.9, dict(PROBS))])
    (t,) = tracks
    trk.restart()
    assert trk.stamp is None and trk.step(0.0, []) == []  # time may start again anywhere
    for k in range(1, 6):
        tracks = trk.step(k * 0.077, [Detection(2.0, 0.0, 0.9, dict(PROBS))])
    (t2,) = tracks
    assert (t.id, t2.id) == (1, 2)
