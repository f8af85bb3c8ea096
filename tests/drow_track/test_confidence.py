"""The reported track confidence ranks: detections' scores and (optionally) existence decay."""

import math

import numpy as np
import pytest

from drow_track.config import LifecycleConfig, TrackerConfig
from drow_track.tracker import Tracker
from drow_track.types import Detection

PROBS = {"wheelchair": 0.1, "walker": 0.1, "person": 0.8}


def _two_tracks(cfg: TrackerConfig, strong: float, weak: float, scans: int = 12):
    """A track at (2, 0) fed detections of score `strong`, one at (-2, 0) of score `weak`;
    returns their confidences after each scan (once both are reported)."""
    trk = Tracker(cfg)
    out = []
    for k in range(scans):
        dets = [Detection(2.0, 0.0, strong, dict(PROBS)), Detection(-2.0, 0.0, weak, dict(PROBS))]
        tracks = trk.step(k * 0.077, dets)
        by_side = {np.sign(t.position[0]): t.confidence for t in tracks}
        if len(by_side) == 2:
            out.append((by_side[1.0], by_side[-1.0]))
    return out


def test_strong_detections_give_more_confidence_than_weak_ones():
    confs = _two_tracks(TrackerConfig(), 0.95, 0.35)  # both above min_detection_score (0.3)
    assert confs and all(a > b for a, b in confs)
    # the LLR alone (weight 0, uncalibrated: the calibration reads this scan's score too) cannot
    # tell them apart: identical geometry, identical confidence
    off = TrackerConfig(lifecycle=LifecycleConfig(score_evidence_weight=0.0)).uncalibrated()
    assert all(a == pytest.approx(b) for a, b in _two_tracks(off, 0.95, 0.35))


def test_survival_bounds_the_evidence_and_keeps_it_ranking():
    lc = LifecycleConfig(score_evidence_survival_per_s=0.05)  # 0.79 per 13-Hz scan
    cfg = TrackerConfig(lifecycle=lc).uncalibrated()
    confs = _two_tracks(cfg, 0.95, 0.6, scans=40)
    cap = 1 / (1 + math.exp(-cfg.lifecycle.score_cap))
    last = confs[-1]
    assert last[0] < cap and last[0] > last[1]  # not saturated at the cap, still ranked
    assert last[0] == pytest.approx(confs[-2][0], rel=1e-6)  # a steady state, not growth


def test_survival_decay_is_the_log_odds_of_p_times_existence():
    from drow_track.hypotheses import survived

    p = 0.9
    e = np.array([-30.0, -3.0, 0.0, 2.5, 30.0])
    r = 1 / (1 + np.exp(-e))                       # existence probability, then p * r
    np.testing.assert_allclose(survived(e, p), np.log(p * r / (1 - p * r)), rtol=1e-9)
    assert survived(np.array([800.0]), p)[0] == pytest.approx(math.log(p / (1 - p)))  # no overflow
    np.testing.assert_array_equal(survived(e, 1.0), e)


@pytest.mark.parametrize("bad", [dict(score_evidence_prior=1.0), dict(score_evidence_prior=0.0),
                                 dict(score_evidence_survival_per_s=0.0),
                                 dict(score_evidence_survival_per_s=1.5),
                                 dict(score_evidence_weight=-1.0)])
def test_bad_confidence_settings_are_refused(bad):
    with pytest.raises(ValueError, match="score_evidence"):
        LifecycleConfig(**bad)


def test_the_old_per_scan_survival_key_says_what_replaced_it():
    with pytest.raises(ValueError, match="replaced by score_evidence_survival_per_s"):
        LifecycleConfig(score_evidence_survival=0.95)


def _coasting_evidence(stamps: list[float], sources=None) -> tuple[float, list[float]]:
    """One track hit by 11 detections at 13 Hz (t = 0 .. t0), then scans without detections at
    `stamps` (from `sources[k]`), survival 0.5 per second, uncalibrated (confidence =
    sigmoid(E)): its evidence E at t0 and after each of those scans."""
    cfg = TrackerConfig(lifecycle=LifecycleConfig(score_evidence_survival_per_s=0.5,
                                                  coast_young_s=5.0, coast_mature_s=5.0))
    trk = Tracker(cfg.uncalibrated())
    for k in range(11):
        tracks = trk.step(k * 0.077, [Detection(2.0, 0.0, 0.9, dict(PROBS))])
    (t,) = tracks
    e0, out = math.log(t.confidence / (1 - t.confidence)), []
    for k, stamp in enumerate(stamps):
        (t,) = trk.step(stamp, [], source=None if sources is None else sources[k])
        out.append(math.log(t.confidence / (1 - t.confidence)))
    return e0, out


def test_survival_decays_per_second_whatever_the_scan_rate():
    """Each scan without a detection adds the miss's LLR and decays the existence over the time
    since the last step (p ** dt), not per step: hand-worked for one laser at 13 Hz, one at
    7.5 Hz and two interleaved at the same stamp or 38.5 ms apart."""
    from drow_track.hypotheses import survived
    from drow_track.scoring import miss_increment

    t0, cfg = 10 * 0.077, TrackerConfig()
    miss = float(miss_increment(cfg.association))
    at13 = [t0 + 0.077 * k for k in range(1, 7)]  # half a second: the confidence stays > 0
    at75 = [t0 + 0.1333 * k for k in range(1, 5)]
    two = sorted(at13 + [t + 0.0385 for t in at13])
    same = [t for t in at13 for _ in (0, 1)]  # both lasers at one stamp: the second has dt = 0

    def by_hand(e: float, stamps: list[float], per_step: bool = False) -> list[float]:
        out, last = [], t0
        for stamp in stamps:
            keep = 0.5 ** (0.077 if per_step else stamp - last)
            e = min(float(survived(np.array([e]), keep)[0]) + miss, cfg.lifecycle.score_cap)
            out.append(e)
            last = stamp
        return out

    for stamps, sources in ((at13, None), (at75, None), (two, ["front", "back"] * 6),
                            (same, ["front", "back"] * 6)):
        e0, got = _coasting_evidence(stamps, sources)
        np.testing.assert_allclose(got, by_hand(e0, stamps), rtol=1e-6, atol=1e-6)
    e0, got = _coasting_evidence(at75)  # a per-scan decay would keep more at 7.5 Hz
    assert got[-1] < by_hand(e0, at75, per_step=True)[-1] - 0.1
