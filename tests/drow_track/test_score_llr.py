"""association.score_llr_weight: a detection is evidence in proportion to its score, in the track
score that confirms tracks and ranks hypotheses (not only in the reported confidence)."""

import math

import numpy as np
import pytest

from drow_track.config import AssociationConfig, TrackerConfig
from drow_track.tracker import Tracker
from drow_track.types import Detection, TrackStatus
from tests.drow_track.helpers import steady

PROBS = {"wheelchair": 0.1, "walker": 0.1, "person": 0.8}


def _first_confirmed(cfg: TrackerConfig, score: float, scans: int = 30) -> int | None:
    trk = Tracker(cfg)
    for k in range(scans):
        tracks = trk.step(k * 0.077, [Detection(2.0, 0.0, score, dict(PROBS))])
        if any(t.status == TrackStatus.CONFIRMED for t in tracks):
            return k
    return None


def test_weak_detections_confirm_later_or_never_and_strong_ones_sooner():
    """A detection at the same spot every scan gains about 6 per hit from geometry alone (the
    confirmation threshold): the score term has to be weighed against that."""
    every = AssociationConfig(min_detection_score=0.0)  # the score floor would hide them
    off = steady(TrackerConfig(association=every))  # past the start-up warm-up
    base = _first_confirmed(off, 0.2)
    assert base is not None and _first_confirmed(off, 0.95) == base  # the score plays no part
    on = steady(TrackerConfig(association=every.model_copy(update={"score_llr_weight": 4.0})))
    assert _first_confirmed(on, 0.95) < base  # 4 logit(0.95) = +11.8 per hit: sooner
    assert _first_confirmed(on, 0.2, scans=12) is None  # 4 logit(0.2) = -5.5 per hit: not soon


def test_the_score_term_is_the_clipped_log_odds_against_the_prior():
    """Hand-worked: two scans of one detection at the same place, score 0.8, prior 0.5, w 2:
    the second hit's gain exceeds the unweighted one by 2 ln(0.8 / 0.2)."""
    def score_after(w: float) -> float:
        trk = Tracker(TrackerConfig(association=AssociationConfig(score_llr_weight=w)))
        for k in range(2):
            trk.step(k * 0.077, [Detection(2.0, 0.0, 0.8, dict(PROBS))])
        return float(np.max(trk.leaves.score))
    assert score_after(2.0) - score_after(0.0) == pytest.approx(2 * math.log(4.0), rel=1e-9)


def test_detections_below_the_score_floor_are_ignored():
    cfg = TrackerConfig()
    assert cfg.association.min_detection_score == 0.25  # the shipped floor (config/tracker.yaml)
    trk = Tracker(cfg)
    for k in range(10):
        tracks = trk.step(k * 0.077, [Detection(2.0, 0.0, 0.24, dict(PROBS)),
                                      Detection(-2.0, 0.0, 0.26, dict(PROBS))])
    assert tracks and all(t.position[0] < 0 for t in tracks)  # only the one at or above it
