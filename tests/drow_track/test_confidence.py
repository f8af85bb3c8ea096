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
    cfg = TrackerConfig(lifecycle=LifecycleConfig(score_evidence_survival=0.8)).uncalibrated()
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
                                 dict(score_evidence_survival=0.0),
                                 dict(score_evidence_survival=1.5),
                                 dict(score_evidence_weight=-1.0)])
def test_bad_confidence_settings_are_refused(bad):
    with pytest.raises(ValueError, match="score_evidence"):
        LifecycleConfig(**bad)
