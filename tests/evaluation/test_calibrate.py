"""`drow-eval calibrate`: the fitted checkpoint scores detections as the fit says, and its
thresholds are the peak-F1 points of the calibrated scores; ECE and reliability in `drow-eval`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from evaluation.calibrate import consumer_view, outcomes, pooled
from evaluation.frames import DetArrays, EvalFrames
from drow_detect.data.ground_truth import Annotations

SIM_ONLY = Path(__file__).resolve().parents[2] / "drow_detect" / "weights" / "sim_only.pt"


def _frames():
    """Two frames, hand-worked: frame 0 has a person at (2, 0) and a walker at (0, 3); frame 1 a
    person at (1, 1)."""
    ann0 = Annotations(0, {"person": np.array([[2.0, 0.0]]), "walker": np.array([[3.0, np.pi / 2]]),
                           "wheelchair": np.zeros((0, 2))})
    ann1 = Annotations(1, {"person": np.array([[np.sqrt(2), np.pi / 4]]), "walker": np.zeros((0, 2)),
                           "wheelchair": np.zeros((0, 2))})
    # probs over (wheelchair, walker, person)
    d0 = DetArrays(np.array([[2.1, 0.0], [0.0, 3.0], [5.0, 5.0]]), np.array([0.9, 0.8, 0.7]),
                   ("person", "person", "walker"),
                   np.array([[0.1, 0.1, 0.8], [0.1, 0.3, 0.6], [0.1, 0.7, 0.2]]))
    d1 = DetArrays(np.array([[1.0, 1.1]]), np.array([0.4]), ("person",),
                   np.array([[0.0, 0.2, 0.8]]))
    return EvalFrames.build(("wheelchair", "walker", "person"),
                            [("a:0", ann0, d0), ("a:1", ann1, d1)])


def test_outcomes_count_a_detection_for_its_own_class_only():
    f = _frames()
    # person at (2.1, 0) matches; "person" at the walker's place is wrong for its class; the
    # walker far away matches nothing; frame 1's person matches
    assert outcomes(f, 0.5).tolist() == [1, 0, 0, 1]
    view = consumer_view(f)
    assert np.allclose(view.det_class_score.sum(axis=1), f.det_score)


def test_pooled_frames_equal_frames_built_together():
    f = _frames()
    both = pooled([f, f])
    assert both.n_frames == 4 and len(both.det_score) == 8
    assert outcomes(both, 0.5).tolist() == [1, 0, 0, 1] * 2
    assert both.gt_start.tolist() == [0, 2, 3, 5, 6]


def test_calibrate_command_end_to_end(tmp_path):
    from drow_detect.calibration import calibrated
    from drow_detect.config import CalibrationConfig
    from drow_detect.detector import Detector
    from evaluation.cli import main as eval_main
    from evaluation.sim.cli import main as sim_main

    assert sim_main(["--out", str(tmp_path / "sim"), "--split", "val", "--scans", "300",
                     "--seed", "4", "--annotate-all", "--quiet"]) == 0
    data = tmp_path / "sim" / "val"
    out = tmp_path / "cal.pt"
    assert eval_main(["calibrate", "--model", str(SIM_ONLY), "--data", str(data),
                      "--out", str(out), "-q"]) == 0
    report = json.loads(out.with_suffix(".calibration.json").read_text())
    cal = Detector.load(out).config.calibration
    assert cal.coefficients and set(cal.thresholds) <= {"wheelchair", "walker", "person"}
    assert all(0.0 <= t <= 1.0 for t in cal.thresholds.values())
    assert report["reliability_after"]["ece"] <= report["reliability_before"]["ece"] + 1e-9
    # the calibrated detector's scores are the map of the raw detector's
    raw = Detector.load(SIM_ONLY).with_calibration(CalibrationConfig())
    from drow_detect.data.sources import annotated_scans
    scan = next(s for s, a in annotated_scans(data) if len(raw.detect(s)) > 2)
    r_dets, c_dets = raw.detect(scan), Detector.load(out).detect(scan)
    by_xy = {(round(d.x, 6), round(d.y, 6)): d for d in c_dets}
    for d in r_dets:
        k = raw.classes.index(d.cls)
        p = d.probs[d.cls] / sum(d.probs.values())
        want = calibrated(np.array([d.score]), np.array([p]), [k], raw.classes, cal)[0]
        assert by_xy[(round(d.x, 6), round(d.y, 6))].score == pytest.approx(want)
    # drow-eval reports the ECE and the precision/recall at the stored thresholds
    assert eval_main(["--data", str(data), "--model", str(out), "--out", str(tmp_path / "ev"),
                      "--no-plots", "-q"]) == 0
    m = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    assert 0.0 <= m["reliability"]["ece"] <= 1.0
    for c, op in m["operating_point"].items():
        assert op["threshold"] == pytest.approx(cal.thresholds.get(c, 0.0))


def test_source_weights_give_every_source_the_same_weight_per_class():
    from evaluation.calibrate import Negatives, source_weights
    small, big = _frames(), pooled([_frames()] * 3)  # 3 person + 1 walker; 9 + 3
    neg_small = Negatives(np.array([0.5, 0.6]), np.array([0.9, 0.9]), ("person", "walker"))
    w_det, w_neg = source_weights([small, big], [neg_small, Negatives.empty()])
    assert len(w_det) == 16 and len(w_neg) == 2
    names = [small.classes[i] for i in pooled([small, big]).det_cls]
    src = np.r_[np.zeros(4), np.ones(12)]
    for c in ("person", "walker"):
        in_c = np.array([n == c for n in names])
        neg_c = np.array([n == c for n in neg_small.cls])
        small_total = w_det[in_c & (src == 0)].sum() + w_neg[neg_c].sum()
        big_total = w_det[in_c & (src == 1)].sum()
        assert small_total == pytest.approx(big_total)
        # total weight of a class equals its count: the mean weight stays 1
        assert small_total + big_total == pytest.approx(in_c.sum() + neg_c.sum())


def test_weighted_fit_equals_the_fit_on_repeated_samples():
    """Weight 2 on a sample is the same likelihood as the sample twice (an independent check)."""
    from drow_detect.calibration import features, fit_logistic
    rng = np.random.default_rng(3)
    x = features(rng.uniform(0.05, 0.95, 400), rng.uniform(0.3, 1.0, 400))
    y = (rng.random(400) < 0.5 + 0.4 * (x[:, 0] > 0)).astype(float)
    w = np.where(np.arange(400) < 100, 2.0, 1.0)
    rep = np.r_[np.arange(400), np.arange(100)]
    assert fit_logistic(x, y, weight=w) == pytest.approx(fit_logistic(x[rep], y[rep]), abs=2e-3)
    with pytest.raises(ValueError, match="positive weight"):
        fit_logistic(x, y, weight=np.zeros(400))
