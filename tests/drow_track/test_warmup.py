"""lifecycle.warmup_*: at start-up (the first scan, or scans again after they stopped) a
detection scored at least warmup_confirm_score confirms its track at once; in steady state the
LLR confirms as before."""

import pytest

from drow_track.config import LifecycleConfig, TrackerConfig, config_from_mapping
from drow_track.tracker import Tracker
from drow_track.types import Detection, TrackStatus

PROBS = {"wheelchair": 0.1, "walker": 0.1, "person": 0.8}
T = 0.077


def _cfg(**kw) -> TrackerConfig:
    return TrackerConfig(lifecycle=LifecycleConfig(**{"warmup_s": 0.5, **kw}))


def _confirmed(tracks) -> list:
    return [t for t in tracks if t.status == TrackStatus.CONFIRMED]


def _first_confirmed(trk: Tracker, t0: float, x: float, score: float, n: int = 6) -> int | None:
    """The scan (0 = at t0) at which one detection per scan at (x, 0) has a confirmed track."""
    for k in range(n):
        if any(abs(t.state[0] - x) < 0.2 for t in _confirmed(
                trk.step(t0 + k * T, [Detection(x, 0.0, score, dict(PROBS))]))):
            return k
    return None


def test_a_sure_enough_detection_at_start_up_confirms_at_once_a_weaker_one_by_the_llr():
    assert TrackerConfig().lifecycle.warmup_s == 0.5  # on by default (config/tracker.yaml)
    assert _first_confirmed(Tracker(_cfg(warmup_s=None)), 0.0, 2.0, 0.6) == 2  # off: third hit
    assert _first_confirmed(Tracker(_cfg()), 0.0, 2.0, 0.6) == 0
    assert _first_confirmed(Tracker(_cfg()), 0.0, 2.0, 0.5) == 0  # at the score: sure enough
    assert _first_confirmed(Tracker(_cfg()), 0.0, 2.0, 0.45) == 2
    assert _first_confirmed(Tracker(_cfg(warmup_confirm_score=0.7)), 0.0, 2.0, 0.6) == 2


def test_the_warm_up_ends_after_warmup_s_and_starts_again_after_a_gap():
    trk = Tracker(_cfg())
    for k in range(10):  # 0.7 s of one person: the warm-up is over
        trk.step(k * T, [Detection(2.0, 0.0, 0.9, dict(PROBS))])
    t = 10 * T
    assert _first_confirmed(trk, t, 5.0, 0.9) == 2  # someone new in steady state: the LLR
    gap = t + 6 * T + 1.5  # the scans stop for 1.5 s (> warmup_gap_s): a start-up again
    assert _first_confirmed(trk, gap, -3.0, 0.9) == 0
    short = Tracker(_cfg(warmup_gap_s=2.0))
    for k in range(10):
        short.step(k * T, [Detection(2.0, 0.0, 0.9, dict(PROBS))])
    assert _first_confirmed(short, 10 * T + 1.5, -3.0, 0.9) == 2  # 1.5 s is no gap under 2 s


def test_someone_first_seen_later_in_the_warm_up_confirms_at_once_up_to_its_end():
    trk = Tracker(_cfg())
    for k in range(4):  # 0.23 s of one person at (2, 0)
        trk.step(k * T, [Detection(2.0, 0.0, 0.9, dict(PROBS))])
    assert _first_confirmed(trk, 4 * T, -3.0, 0.9) == 0  # a second person at 0.31 s
    at_end = Tracker(_cfg(warmup_s=0.5))
    at_end.step(0.0, [])
    assert _first_confirmed(at_end, 0.5, 4.0, 0.9) == 0  # 0.5 s after the start: still in it
    after = Tracker(_cfg(warmup_s=0.5))
    after.step(0.0, [])
    after.step(0.3, [])  # no gap: the start-up is still the one at 0
    assert _first_confirmed(after, 0.5 + 1e-3, 4.0, 0.9) == 2  # just after it: the LLR


def test_a_sure_detection_beside_a_confirmed_track_in_the_warm_up_confirms_no_second_track():
    trk = Tracker(_cfg())
    (t,) = trk.step(0.0, [Detection(2.0, 0.0, 0.9, dict(PROBS))])
    assert t.status == TrackStatus.CONFIRMED
    tracks = trk.step(T, [Detection(2.0, 0.0, 0.9, dict(PROBS)),
                          Detection(2.3, 0.0, 0.9, dict(PROBS))])
    assert [c.id for c in _confirmed(tracks)] == [t.id]


def test_config_keys_and_bounds():
    cfg = config_from_mapping({"lifecycle": {"warmup_s": 0.4, "warmup_confirm_score": 0.6}})
    assert (cfg.lifecycle.warmup_s, cfg.lifecycle.warmup_confirm_score) == (0.4, 0.6)
    with pytest.raises(ValueError, match="lifecycle.warmup_confirm_score"):
        config_from_mapping({"lifecycle": {"warmup_confirm_score": 1.5}})
