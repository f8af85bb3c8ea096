"""Tracker.step over bad stamps: repeated scans, several sensors, and long gaps (issue 12, items 1-2)."""

import logging
import math

import numpy as np
import pytest

from drow_track import lifecycle
from drow_track.config import TrackerConfig, default_config_path, load_config
from drow_track.tracker import Tracker
from drow_track.types import Detection, TrackStatus
from tests.drow_track.helpers import STEADY

D = Detection(2.0, 0.0, 0.9, {"walker": 0.9})
PERIOD = 1.0 / 13.0


def confirmed_tracker(scans: int = 20) -> tuple[Tracker, float]:
    """A tracker holding one mature confirmed track at D; returns it and the last stamp."""
    tr = Tracker(STEADY)
    t = 0.0
    for k in range(scans):
        t = k * PERIOD
        out = tr.step(t, [D])
    assert len(out) == 1 and out[0].status is TrackStatus.CONFIRMED
    return tr, t


# ------------------------------------------------------------------ item 1: repeated stamps
def test_repeated_stamp_is_no_new_evidence(caplog):
    """Four copies of one scan at one stamp do not confirm a track; three are refused."""
    tr = Tracker(STEADY)
    with caplog.at_level(logging.WARNING):
        outs = [tr.step(1.0, [D], include_tentative=True) for _ in range(4)]
    assert tr.out_of_order == 3 and "out-of-order" in caplog.text
    assert all(len(o) == 1 and o[0].status is TrackStatus.TENTATIVE and o[0].hits == 1 for o in outs)
    assert tr.step(1.0, [D]) == [] and tr.out_of_order == 4
    # the same four scans at distinct stamps do confirm: the refusal is what keeps it tentative
    fresh = Tracker(STEADY)
    assert [fresh.step(1.0 + k * PERIOD, [D]) for k in range(4)][-1]


def test_repeat_counted_like_a_stamp_going_back():
    """A repeat and a stamp going back: same counter, same answer (the previous tracks)."""
    tr, t = confirmed_tracker(6)
    before = tr.step(t + PERIOD, [D])
    n = tr.out_of_order
    again = tr.step(t + PERIOD, [Detection(5.0, 5.0)])
    back = tr.step(t, [Detection(5.0, 5.0)])
    assert tr.out_of_order == n + 2
    ids = [x.id for x in before]
    assert [x.id for x in again] == ids and [x.id for x in back] == ids
    assert again[0].hits == before[0].hits and tr.stamp == t + PERIOD


def test_two_sources_may_share_a_stamp():
    """An equal stamp from another source is a second update at dt = 0; each source repeats are refused."""
    tr = Tracker(STEADY)
    for k in range(3):
        t = k * PERIOD
        a = tr.step(t, [D], source="laser_front")
        b = tr.step(t, [Detection(2.02, 0.01)], source="laser_rear", include_tentative=True)
    assert tr.out_of_order == 0
    assert b[0].hits == 6 and b[0].misses == 0 and b[0].status is TrackStatus.CONFIRMED
    assert tr.source_stamps == {"laser_front": t, "laser_rear": t}
    tr.step(t, [D], source="laser_front")
    tr.step(t, [D], source="laser_rear")
    assert tr.out_of_order == 2
    tr.step(t, [D])  # the anonymous source has not sent this stamp yet
    assert tr.out_of_order == 2 and tr.source_stamps[None] == t
    assert a and a[0].id == b[0].id


def test_other_source_older_than_tracker_time_is_refused():
    """Time never goes back for prediction: a scan older than the latest of any source is refused."""
    tr = Tracker(STEADY)
    tr.step(1.0, [D], source="a")
    tr.step(1.1, [D], source="b")
    tr.step(1.05, [D], source="a")  # newer than a's last, older than the tracker's time
    assert tr.out_of_order == 1 and tr.stamp == 1.1 and tr.source_stamps["a"] == 1.0
    tr.step(1.1, [D], source="a")  # equal to the tracker's time, new for "a": accepted
    assert tr.out_of_order == 1 and tr.source_stamps["a"] == 1.1


def test_positional_call_signature_unchanged():
    tr = Tracker(STEADY)
    out = tr.step(0.0, [D], True, (0.0, 0.0))
    assert len(out) == 1 and out[0].status is TrackStatus.TENTATIVE


# ------------------------------------------------------------------ item 2: long gaps
def test_gap_longer_than_coasting_deletes_before_association():
    """After 10 s unseen the old track is gone; the detection starts a new, tentative one."""
    tr, t = confirmed_tracker()
    old = tr.step(t + PERIOD, [D])[0]
    out = tr.step(t + PERIOD + 10.0, [D], include_tentative=True)
    assert len(out) == 1 and out[0].id != old.id
    assert out[0].status is TrackStatus.TENTATIVE and out[0].hits == 1
    assert tr.step(t + PERIOD + 10.0 + PERIOD, [D]) == []  # not confirmed again in one more scan


@pytest.mark.parametrize("gap", [1e3, 1e300, 1.7e308])
def test_huge_gap_stays_finite(gap):
    tr, t = confirmed_tracker()
    out = tr.step(t + gap, [D, Detection(3.0, 1.0)], include_tentative=True)
    assert len(out) == 2 and all(x.hits == 1 for x in out)
    for x in out + tr.step(math.nextafter(t + gap, math.inf), [D], include_tentative=True):
        assert np.isfinite(x.state).all() and np.isfinite(x.covariance).all()
        assert 0.0 <= x.confidence <= 1.0
    assert np.isfinite(tr.leaves.P).all() and np.isfinite(tr.leaves.score).all()


def test_gap_within_coasting_counts_the_lost_scans():
    """A mature track survives a 1 s gap; its misses (and age) include the ~12 scans the gap lost."""
    tr, t = confirmed_tracker()
    before = tr.step(t + PERIOD, [D])[0]
    cfg = TrackerConfig().lifecycle
    assert before.hits >= cfg.mature_hits and cfg.coast_mature_s > 1.0
    gap = 1.0
    after = tr.step(t + PERIOD + gap, [])[0]
    lost = round(gap / cfg.scan_period_s) - 1
    assert after.id == before.id and after.status is TrackStatus.COASTING
    assert after.misses == before.misses + lost + 1 and after.age == before.age + lost + 1
    assert after.age >= after.hits + after.misses - 1
    hit = tr.step(t + 2 * PERIOD + gap, [D])[0]
    assert hit.id == before.id and hit.status is TrackStatus.CONFIRMED


def test_a_slower_laser_steady_scans_are_no_gap_but_its_lost_scans_are():
    """A 7.5-Hz laser with the 13-Hz default scan_period_s: once the tracker has measured the
    period (drow_track.periods), each steady 133-ms step is one scan (age +1), and a step of 3
    periods counts the 2 scans lost (the configured period alone books one per step)."""
    period, tr, ages = 0.1333, Tracker(STEADY), []
    for k in range(20):
        (t,) = tr.step(k * period, [D]) or [None]
        ages.append(None if t is None else t.age)
    assert tr.gap_period() == pytest.approx(period, rel=1e-6)
    assert ages[-1] - ages[9] == 10 and t.misses == ages[-1] - 20  # no lost scan after step 4
    (after,) = tr.step(22 * period, [D])
    assert after.age == ages[-1] + 2 + 1 and after.misses == t.misses + 2


def test_young_and_tentative_tracks_follow_elapsed_time():
    cfg = TrackerConfig().lifecycle
    tr = Tracker(STEADY)
    tr.step(0.0, [D])
    out = tr.step(cfg.coast_tentative_s + 0.01, [D], include_tentative=True)
    assert len(out) == 1 and out[0].hits == 1  # the tentative track did not bridge the gap
    tr = Tracker(STEADY)
    for k in range(6):
        young = tr.step(k * PERIOD, [D])
    assert young and young[0].hits < cfg.mature_hits
    t = 5 * PERIOD + cfg.coast_young_s + 0.01
    assert all(x.id != young[0].id for x in tr.step(t, [D], include_tentative=True))


def test_tentative_coast_time_is_in_scans_of_the_slowest_laser():
    """`coast_tentative_s` is ~3 scans of the nominal 13-Hz period: a slower laser stretches it to as
    many of its own scans (hand-worked: 0.25 s x 0.1333 / 0.077), a faster one never shortens it."""
    lc = TrackerConfig().lifecycle
    assert lifecycle.tentative_coast_s(lc) == lc.coast_tentative_s
    assert lifecycle.tentative_coast_s(lc, 0.05) == lc.coast_tentative_s
    assert lifecycle.tentative_coast_s(lc, 0.1333) == pytest.approx(0.25 * 0.1333 / 0.077)


@pytest.mark.parametrize("hz", [3.0, 7.5, 13.0])
def test_tentative_track_survives_one_missed_scan_at_any_rate(hz):
    """A second object seen, missed once, seen again keeps its tentative track at 7.5 Hz as at
    13 Hz (at 7.5 Hz the 13-Hz 0.25 s was under two scans: one miss deleted it, and the object
    started over)."""
    period = 1.0 / hz
    far = Detection(6.0, 3.0, 0.9, {"person": 0.9})
    seen = [True, True, True, False, True]  # steps 2-4: far's birth, its miss, its return
    tr = Tracker(STEADY)
    for k in range(2):  # D alone: two steps measure the laser's period
        tr.step(k * period, [D])
    for k, on in enumerate(seen[2:], start=2):
        out = tr.step(k * period, [D, far] if on else [D], include_tentative=True)
    assert tr.scan_period() == pytest.approx(period)
    (trk,) = [t for t in out if np.hypot(t.position[0] - 6.0, t.position[1] - 3.0) < 0.5]
    assert trk.hits == 2  # the birth's track took the return: one track, two hits


@pytest.mark.parametrize("hz", [3.0, 7.5, 13.0])
def test_a_young_confirmed_track_coasts_at_least_as_long_as_a_tentative_one(hz):
    """Below ~5 Hz the stretched tentative coast time passes coast_young_s (0.6 s); a young
    confirmed track missed once must not then be deleted where a tentative one would live."""
    period = 1.0 / hz
    tr = Tracker(STEADY)
    for k in range(5):  # confirmed, still young (5 hits < mature_hits)
        out = tr.step(k * period, [D])
    (young,) = out
    assert young.status is TrackStatus.CONFIRMED and young.hits < tr.config.lifecycle.mature_hits
    tr.step(5 * period, [])  # one missed scan
    (back,) = tr.step(6 * period, [D])
    assert back.id == young.id and back.hits == young.hits + 1
    lc = tr.config.lifecycle
    assert lifecycle.tentative_coast_s(lc, 1 / 3.0) > lc.coast_young_s  # the case this guards


def test_lifecycle_time_fields_in_yaml_and_consistent():
    """The new fields ship in config/tracker.yaml; the tentative coast time is about 3 nominal scans."""
    text = default_config_path().read_text()
    for key in ("coast_tentative_s", "scan_period_s", "max_gate_detections",
                "max_cluster_tracks", "max_cluster_detections", "max_murty_tracks"):
        assert f"\n  {key}:" in text
    lc = load_config(default_config_path()).lifecycle
    assert lc == TrackerConfig().lifecycle
    assert 2 * lc.scan_period_s < lc.coast_tentative_s < 4 * lc.scan_period_s
    assert lc.coast_tentative_s < lc.coast_young_s < lc.coast_mature_s


def test_a_laser_that_stops_publishing_no_longer_sets_the_scan_period():
    """A 5-Hz laser beside a 13-Hz one sets the slowest period (and with it how long tentative
    tracks coast); once it has been silent for over a second (unplugged), the 13-Hz laser's
    period is the tracker's again, not the dead laser's."""
    tr = Tracker(STEADY)
    for k in range(6):
        tr.step(k * 0.2, [], source="slow")
        for j in range(1, 3):
            tr.step(k * 0.2 + j * PERIOD, [], source="fast")
    assert tr.scan_period() == pytest.approx(0.2)
    t = 5 * 0.2 + 2 * PERIOD
    while t < 5 * 0.2 + 1.2:  # the slow laser is gone
        t += PERIOD
        tr.step(t, [D], source="fast")
    assert tr.scan_period() == pytest.approx(PERIOD)
    lc = tr.config.lifecycle
    assert lifecycle.tentative_coast_s(lc, tr.scan_period()) == lc.coast_tentative_s
