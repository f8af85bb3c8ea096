"""The calibrated track confidence: its features, its map, what the tracker reports."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drow_track.config import ConfidenceConfig, ConfigError, LifecycleConfig, TrackerConfig, \
    config_from_mapping
from drow_track.scoring import calibrated_confidence, confidence, confidence_features
from drow_track.tracker import Tracker
from drow_track.types import Detection

PROBS = {"wheelchair": 0.1, "walker": 0.1, "person": 0.8}
COEF = (0.2, 1.5, 0.3, -0.4)


def _sigmoid(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-z))


def test_features_hand_worked():
    lc = LifecycleConfig(score_cap=12.0, score_evidence_clip=4.0)
    x = confidence_features(np.array([3.0, 40.0, -50.0, 1.0]),
                            np.array([True, True, False, True]),
                            np.array([0.8, 0.9999999, 0.9, math.nan]), lc)
    np.testing.assert_allclose(x, [[3.0, 1.0, math.log(4.0)],   # logit(0.8) = ln 4
                                   [12.0, 1.0, 4.0],             # E and logit(s) clipped
                                   [-12.0, 0.0, 0.0],            # no hit now: no score term
                                   [1.0, 1.0, 0.0]], rtol=1e-12)  # score unknown: no term


def test_calibrated_confidence_hand_worked_and_off():
    cfg = TrackerConfig(confidence=ConfidenceConfig(calibration=COEF))
    got = calibrated_confidence(np.array([3.0, 3.0]), np.array([True, False]),
                                np.array([0.8, 0.8]), cfg)
    np.testing.assert_allclose(got, [_sigmoid(0.2 * 3 + 1.5 + 0.3 * math.log(4.0) - 0.4),
                                     _sigmoid(0.2 * 3 - 0.4)], rtol=1e-12)
    off = cfg.uncalibrated()
    assert off.confidence.calibration is None
    np.testing.assert_allclose(calibrated_confidence(np.array([3.0]), np.array([True]),
                                                     np.array([0.8]), off), confidence(3.0))


@settings(max_examples=60, deadline=None)
@given(e=st.floats(-20, 20), s1=st.floats(0.01, 0.99), s2=st.floats(0.01, 0.99),
       de=st.floats(0, 10))
def test_calibrated_confidence_is_monotone(e, s1, s2, de):
    cfg = TrackerConfig()
    lo, hi = sorted((s1, s2))
    c = lambda ev, h, s: float(calibrated_confidence(np.array([ev]), np.array([h]),  # noqa: E731
                                                     np.array([s]), cfg)[0])
    assert c(e, True, hi) >= c(e, True, lo)            # a better detection: no less
    assert c(e + de, True, lo) >= c(e, True, lo)       # more evidence: no less
    weakest = cfg.association.min_detection_score         # the weakest detection it takes
    assert c(e, True, weakest) >= c(e, False, weakest)  # a hit, even by it: no less than a miss


@pytest.mark.parametrize("bad, match", [([-0.1, 1.0, 0.3, 0.0], ">= 0"),
                                        ([0.1, 1.0, -0.3, 0.0], ">= 0"),
                                        ([0.1, float("nan"), 0.3, 0.0], "finite"),
                                        ([0.1, 1.0, 0.3], "confidence.calibration")])
def test_bad_calibrations_are_refused_naming_the_key(bad, match):
    with pytest.raises(ConfigError, match=match) as err:
        config_from_mapping({"confidence": {"calibration": bad}}, "t.yaml")
    assert "t.yaml" in str(err.value) and "confidence.calibration" in str(err.value)


def test_null_calibration_is_accepted():
    assert config_from_mapping({"confidence": {"calibration": None}}).confidence.calibration is None


def test_tracks_report_their_last_score_and_the_calibrated_confidence():
    cfg = TrackerConfig(confidence=ConfidenceConfig(calibration=COEF))
    raw = Tracker(cfg.uncalibrated())
    trk = Tracker(cfg)
    for k, s in enumerate([0.9, 0.6, 0.7, 0.8]):
        dets = [Detection(2.0 + 0.05 * k, 0.0, s, dict(PROBS))]
        got, ref = trk.step(k * 0.077, dets), raw.step(k * 0.077, dets)
    (t,), (r,) = got, ref
    assert t.last_score == pytest.approx(0.8) and t.last_seen == pytest.approx(3 * 0.077)
    e = math.log(r.confidence / (1 - r.confidence))  # the uncalibrated confidence is sigmoid(E)
    assert t.confidence == pytest.approx(_sigmoid(0.2 * e + 1.5 + 0.3 * math.log(4.0) - 0.4),
                                         rel=1e-9)
    # a scan without its detection: h = 0, the last score stays what it was
    (t,), (r,) = trk.step(4 * 0.077, []), raw.step(4 * 0.077, [])
    e = math.log(r.confidence / (1 - r.confidence))
    assert t.last_score == pytest.approx(0.8)
    assert t.confidence == pytest.approx(_sigmoid(0.2 * e - 0.4), rel=1e-9)


def test_a_born_track_keeps_its_detection_score():
    trk = Tracker(TrackerConfig())
    (t,) = trk.step(0.0, [Detection(1.0, 1.0, 0.55, dict(PROBS))], include_tentative=True)
    assert t.last_score == pytest.approx(0.55)


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


def test_another_lasers_scan_does_not_unsee_a_track():
    """h is whether the track took a detection within the last scan period: the other laser's
    scan half a period later keeps h = 1 (only the evidence's survival decay over those 0.04 s
    lowers the confidence); a whole period without a detection is h = 0. Checked against the
    calibration's own terms, so that a refitted calibration still tests the rule."""
    from drow_track.types import FieldOfView

    front = FieldOfView(0.0, 0.0, 0.0, -0.5, 0.5, range_max=10.0)
    back = FieldOfView(0.0, 0.0, math.pi, -0.5, 0.5, range_max=10.0)
    cfg = TrackerConfig()
    a, b, c, d = cfg.confidence.calibration
    keep = cfg.lifecycle.score_evidence_survival_per_s ** 0.04
    # what h = 1 adds to the confidence's log-odds at score 0.9 (its log-odds against the prior
    # 0.5, within the clip: scoring.calibrated_confidence)
    assert cfg.lifecycle.score_evidence_prior == 0.5 and cfg.lifecycle.score_evidence_clip > 2.2
    h_term = b + c * _logit(0.9)
    assert h_term > 1.0
    trk = Tracker(cfg)
    seen, unseen = [], []
    for k in range(12):
        t = k * 0.04
        if k % 2 == 0:  # the front laser sees the person at (2, 0)
            out = trk.step(t, [Detection(2.0, 0.0, 0.9, dict(PROBS))], source="front",
                           field_of_view=front)
            assert len(out) == 1
            seen += [tr.confidence for tr in out]
        else:           # the rear laser cannot see it
            out = trk.step(t, [], source="rear", field_of_view=back)
            unseen += [tr.confidence for tr in out]
            assert all(tr.status.value == "confirmed" for tr in out)
    assert len(seen) >= 4 and len(unseen) >= 4
    # h stays 1: from each front scan to the rear scan after it only the evidence E decays, by
    # the survival over 0.04 s (logit(keep sigmoid(E)), by hand from the front scan's confidence)
    for before, after in zip(seen[-3:], unseen[-3:]):
        e = (_logit(before) - h_term - d) / a
        e_after = _logit(keep / (1.0 + math.exp(-e)))
        assert _logit(after) == pytest.approx(a * e_after + h_term + d, abs=1e-6)
    # a scan of the place 0.1 s (> 0.75 periods) after the last detection, without one: h = 0,
    # so the log-odds lose at least the h term (the miss and the decay lower the evidence too)
    out = trk.step(0.5, [], source="rear", field_of_view=front)
    assert out[0].status.value == "coasting"
    assert _logit(unseen[-1]) - _logit(out[0].confidence) >= h_term - 1e-9


def test_two_lasers_that_both_see_a_track_but_one_misses_it_do_not_swing():
    """The MiR case: both fields of view hold the track, only the front laser detects it; the
    rear scans in between count as misses (coasting) but the confidence does not swing."""
    from drow_track.types import FieldOfView

    everywhere = FieldOfView(0.0, 0.0, 0.0, -math.pi, math.pi, range_max=10.0)
    trk = Tracker(TrackerConfig())
    seen, missed = [], []
    for k in range(16):
        dets = [Detection(2.0, 0.0, 0.9, dict(PROBS))] if k % 2 == 0 else []
        out = trk.step(k * 0.04, dets, source="front" if k % 2 == 0 else "rear",
                       field_of_view=everywhere)
        (seen if k % 2 == 0 else missed).extend(tr.confidence for tr in out)
    assert missed and min(missed[-3:]) > 0.9 and max(seen[-3:]) - min(missed[-3:]) < 0.06


def test_three_lasers_at_7_5_hz_do_not_unsee_a_track_between_their_scans():
    """The Leigh robot's case: three 7.5-Hz lasers 44 ms apart. The left one detects the track,
    the rear one cannot see it, the right one sees it and misses it 89 ms after the detection.
    h holds for 0.75 of the slowest laser's measured period (100 ms), not of the nominal 13-Hz
    one (58 ms), so the confidence does not swing on the right laser's scans."""
    from drow_track.types import FieldOfView

    everywhere = FieldOfView(0.0, 0.0, 0.0, -math.pi, math.pi, range_max=10.0)
    behind = FieldOfView(0.0, 0.0, math.pi, -0.5, 0.5, range_max=10.0)
    trk = Tracker(TrackerConfig())
    seen, missed = [], []
    for k in range(45):
        src = ("left", "rear", "right")[k % 3]
        dets = [Detection(2.0, 0.0, 0.9, dict(PROBS))] if src == "left" else []
        out = trk.step(k * 0.1333 / 3, dets, source=src,
                       field_of_view=behind if src == "rear" else everywhere)
        {"left": seen, "right": missed}.get(src, []).extend(tr.confidence for tr in out)
    assert trk.scan_period() == pytest.approx(0.1333, rel=1e-6)
    assert missed and min(missed[-4:]) > 0.9 and max(seen[-3:]) - min(missed[-4:]) < 0.06


def test_scan_period_is_the_slowest_sources_and_gap_period_the_fastest():
    """The tracker's periods are its sources' measured ones (drow_track.periods): h over the
    slowest, lost scans over the fastest; the configured period until one is measured."""
    trk = Tracker(TrackerConfig())
    nominal = TrackerConfig().lifecycle.scan_period_s
    assert trk.scan_period() == trk.gap_period() == nominal  # nothing measured yet
    for k in range(6):
        trk.step(0.1 * k, [], source="a")             # 10 Hz
        if k % 2 == 0:
            trk.step(0.1 * k + 0.06, [], source="c")  # 5 Hz
    assert trk.scan_period() == pytest.approx(0.2) and trk.gap_period() == pytest.approx(0.1)
