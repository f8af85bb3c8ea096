"""Properties of `Detector` (a tiny random network, tests/detect/helpers.py) on any scan.

On any scan of 20-600 beams, any geometry and any readings (NaN, inf, 0, negative, far), the
detector returns detections with finite positions, scores in [0, 1], a configured class, class
probabilities in [0, 1] summing to 1 with the class their argmax, sorted by decreasing score;
a scan without a valid beam has no detections; `detect_batch` agrees with `detect`.
Each example runs the network, so the fast run keeps to a few dozen examples.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import event
from hypothesis import strategies as st

from drow_detect.config import CalibrationConfig, DetectorConfig
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from tests.detect.helpers import random_net
from tests.property.twice import fast_and_slow

CONFIGS = ("default", "every_window_votes", "calibrated")


@functools.cache
def detector(kind: str) -> Detector:
    base = DetectorConfig()
    if kind == "default":
        cfg = base
    elif kind == "every_window_votes":  # many votes, many detections
        cfg = base.model_copy(update={"voting": base.voting.model_copy(update={"threshold": 0.0})})
    else:
        cal = CalibrationConfig(coefficients={"wheelchair": (1.0, 0.5, -0.2),
                                              "walker": (2.0, 0.0, 0.3),
                                              "person": (0.5, 1.0, 0.0)})
        cfg = base.model_copy(update={
            "calibration": cal,
            "voting": base.voting.model_copy(update={"threshold": 0.2})})
    return Detector(random_net(3, seed=1), cfg)


SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.5, 29.96, 1e6, 1e15]


@st.composite
def scans(draw: st.DrawFn) -> Scan:
    """A scene of walls and leg-sized blobs (seeded numpy) with hypothesis-placed specials."""
    n = draw(st.integers(20, 600))
    inc_max = 2 * math.pi / (n - 1)
    inc = draw(st.one_of(st.floats(1e-4, inc_max), st.sampled_from([math.radians(0.5), inc_max])))
    inc *= draw(st.sampled_from([1.0, -1.0]))
    angle_min = draw(st.floats(-math.pi, math.pi))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    r = np.full(n, rng.uniform(1.0, 25.0))
    for _ in range(rng.integers(0, 6)):  # walls and blobs over random beam spans
        a = rng.integers(0, n)
        b = min(n, a + rng.integers(1, max(2, n // 4)))
        r[a:b] = rng.uniform(0.3, 25.0) + rng.normal(0, 0.02, b - a)
    specials = draw(st.lists(st.tuples(st.integers(0, n - 1), st.sampled_from(SPECIAL)),
                             max_size=n // 2))
    for i, v in specials:
        r[i] = v
    if draw(st.integers(0, 7)) == 0:
        r[:] = draw(st.sampled_from(SPECIAL))  # a scan of one value (maybe no valid beam)
    rmin = draw(st.sampled_from([0.0, 0.05]))
    rmax = draw(st.sampled_from([math.inf, 29.95, 8.0]))
    return Scan(r, angle_min, inc, rmin, rmax, stamp=12.5, frame_id="laser", seq=1)


def _check(dets: list, det: Detector) -> None:
    classes = det.classes
    scores = [d.score for d in dets]
    assert scores == sorted(scores, reverse=True)
    for d in dets:
        assert math.isfinite(d.x) and math.isfinite(d.y)
        assert 0.0 <= d.score <= 1.0
        assert d.cls in classes and list(d.probs) == list(classes)
        p = np.array([d.probs[c] for c in classes])
        assert np.all(np.isfinite(p)) and np.all((p >= 0) & (p <= 1))
        assert p.sum() == pytest.approx(1.0, abs=1e-9)
        assert d.cls == classes[int(np.argmax(p))]


def check_detector(scan: Scan, kind: str) -> None:
    det = detector(kind)
    dets = det.detect(scan)
    event(f"{kind}: {'no' if not dets else 'some'} detections")
    _check(dets, det)
    if not scan.valid.any():
        assert dets == []
    other = scan.replace(stamp=13.0, seq=2)
    batch = det.detect_batch([scan, other])
    assert len(batch) == 2
    for got in batch:
        _check(got, det)
        assert len(got) == len(dets)
        for a, b in zip(got, dets):
            assert a.cls == b.cls
            assert (a.x, a.y, a.score) == pytest.approx((b.x, b.y, b.score), rel=1e-5, abs=1e-5)


test_detector_outputs, test_detector_outputs_slow = fast_and_slow(
    scans(), st.sampled_from(CONFIGS), fast=25,
)(check_detector)


def test_far_readings_give_no_detection_at_a_wrapped_cell():
    det = detector("every_window_votes")
    near = det.detect(Scan(np.full(50, 5.0), -1.0, 0.01))
    assert near  # this configuration votes from every window
    assert det.detect(Scan(np.full(50, 1e30), -1.0, 0.01)) == []  # beyond any laser: no votes
