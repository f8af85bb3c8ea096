"""association.class_llr_weight: a detection's class probabilities are part of its likelihood
under a track, so a walker track prefers a walker detection to a nearer person detection."""

import math

import numpy as np
import pytest

from drow_track.config import AssociationConfig, ClassConfig, TrackerConfig
from drow_track.scoring import class_llr
from drow_track.tracker import Tracker
from drow_track.types import Detection, TrackStatus
from tests.drow_track.helpers import steady

WALKER = {"wheelchair": 0.02, "walker": 0.9, "person": 0.08}
PERSON = {"wheelchair": 0.02, "walker": 0.08, "person": 0.9}


def test_class_llr_hand_worked():
    """A track sure it is a walker, a detection 0.9 walker: ln(0.9 / (1/3)) = ln 2.7; the same
    track and a person detection (0.08 walker): ln(0.24); a uniform belief gains nothing."""
    post = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [1 / 3, 1 / 3, 1 / 3]])
    lik = np.array([[0.02, 0.9, 0.08], [0.02, 0.08, 0.9], [0.02, 0.08, 0.9]])
    got = class_llr(post, lik)
    assert got == pytest.approx([math.log(2.7), math.log(0.24), 0.0], abs=1e-12)
    # forgetting mixes the uniform in first: (0.98 * 1 + 0.02 / 3) * 0.9 + (0.02 / 3) * 0.1
    mixed = class_llr(post[:1], lik[:1], forgetting=0.02)
    want = math.log(((0.98 + 0.02 / 3) * 0.9 + 0.02 / 3 * 0.1) * 3)
    assert mixed[0] == pytest.approx(want, abs=1e-12)


def test_the_class_term_scales_the_hit_gain_by_its_weight():
    """Two scans of one walker detection at the same place: the second hit's gain with weight w
    exceeds the unweighted one by w times class_llr of the first scan's posterior."""
    def score_after(w: float) -> float:
        trk = Tracker(TrackerConfig(association=AssociationConfig(class_llr_weight=w)))
        for k in range(2):
            trk.step(k * 0.077, [Detection(2.0, 0.0, 0.8, dict(WALKER))])
        return float(np.max(trk.leaves.score))
    cfg = ClassConfig()
    lik = np.maximum(np.array([[WALKER[c] for c in cfg.names]]), cfg.prob_floor)
    post = lik / lik.sum()  # the posterior after the first detection (uniform prior)
    want = 2.0 * class_llr(post, lik, cfg.forgetting)[0]
    assert want > 0
    assert score_after(2.0) - score_after(0.0) == pytest.approx(want, rel=1e-9)


def _track_takes(weight: float) -> float:
    """A walker track standing at the origin, then one scan with a person detection 0.2 m from it
    and a walker detection 0.32 m from it: the x the confirmed track is reported at."""
    assoc = AssociationConfig(class_llr_weight=weight, k_best=1)
    trk = Tracker(steady(TrackerConfig(association=assoc)))
    for k in range(20):
        tracks = trk.step(k * 0.077, [Detection(0.0, 0.0, 0.9, dict(WALKER))])
    (track,) = [t for t in tracks if t.status == TrackStatus.CONFIRMED]
    tracks = trk.step(20 * 0.077, [Detection(0.2, 0.0, 0.9, dict(PERSON)),
                                   Detection(-0.32, 0.0, 0.9, dict(WALKER))])
    (same,) = [t for t in tracks if t.id == track.id]
    return float(same.position[0])


def test_a_walker_track_takes_the_walker_detection_over_a_nearer_person_one():
    assert _track_takes(0.0) > 0.0  # by position alone: the nearer person detection
    assert _track_takes(1.0) < 0.0  # with its class: the walker detection


def test_the_weight_is_off_by_default_and_never_negative():
    assert AssociationConfig().class_llr_weight == 0.0
    with pytest.raises(ValueError):
        AssociationConfig(class_llr_weight=-1.0)
