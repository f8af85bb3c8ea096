"""Score calibration: the logistic fit, the ECE, and the detector's calibrated scores."""

import math

import numpy as np
import pytest
from scipy.special import expit

from drow_detect.calibration import (calibrated, expected_calibration_error, features,
                                     fit_logistic)
from drow_detect.config import CalibrationConfig, DetectorConfig
from drow_detect.yaml_config import ConfigError, config_from_mapping


def test_fit_recovers_known_coefficients():
    rng = np.random.default_rng(0)
    s = rng.uniform(0.01, 0.99, 40000)
    p = rng.uniform(0.2, 1.0, 40000)
    x = features(s, p)
    true = (1.7, 0.8, -0.6)
    y = (rng.random(40000) < expit(true[0] * x[:, 0] + true[1] * x[:, 1] + true[2])).astype(float)
    a, b, c = fit_logistic(x, y, l2=0.0)
    assert a == pytest.approx(true[0], abs=0.06)
    assert b == pytest.approx(true[1], abs=0.12)
    assert c == pytest.approx(true[2], abs=0.08)


def test_fit_is_a_maximum_of_the_likelihood():
    """No point of a grid around the fit has a higher likelihood (an independent check)."""
    rng = np.random.default_rng(1)
    x = features(rng.uniform(0.05, 0.95, 3000), rng.uniform(0.3, 1.0, 3000))
    y = (rng.random(3000) < expit(2.0 * x[:, 0] + 0.5)).astype(float)
    w = np.array(fit_logistic(x, y, l2=0.0))

    def nll(v):
        z = x @ v[:2] + v[2]
        return float(np.sum(np.logaddexp(0, z) - y * z))

    best = nll(w)
    for d in np.array(np.meshgrid(*[[-0.05, 0, 0.05]] * 3)).reshape(3, -1).T:
        v = w + d
        if v[0] >= 0 and v[1] >= 0:
            assert nll(v) >= best - 1e-6


def test_fit_refuses_bad_features():
    with pytest.raises(ValueError, match="finite"):
        fit_logistic(np.array([[0.0, 1.0], [np.inf, 0.0]]), np.array([0, 1]))
    with pytest.raises(ValueError, match=r"\(n, k\) feature array"):
        fit_logistic(np.zeros(4), np.array([0, 1, 0, 1]))


def test_fit_refuses_bad_labels():
    with pytest.raises(ValueError, match="0 or 1"):
        fit_logistic(np.zeros((3, 2)), np.array([0, 2, 1]))
    with pytest.raises(ValueError, match="one 0/1 label"):
        fit_logistic(np.zeros((3, 2)), np.array([0, 1]))


def test_expected_calibration_error_hand_worked():
    # bin [0.1, 0.2): scores 0.15, 0.15, correct 1 of 2 -> |0.5 - 0.15| = 0.35, weight 2/4
    # bin [0.9, 1.0]: scores 0.95, 1.0, both correct -> |1 - 0.975| = 0.025, weight 2/4
    ece, bins = expected_calibration_error(np.array([0.15, 0.15, 0.95, 1.0]),
                                           np.array([1, 0, 1, 1]))
    assert ece == pytest.approx(0.5 * 0.35 + 0.5 * 0.025)
    assert bins[1]["n"] == 2 and bins[9]["n"] == 2 and bins[9]["accuracy"] == 1.0
    assert sum(b["n"] for b in bins) == 4


def test_calibrated_scores_by_class():
    cfg = CalibrationConfig(coefficients={"person": (2.0, 1.0, -1.0)})
    classes = ("wheelchair", "walker", "person")
    s = np.array([0.8, 0.8, 0.3])
    p = np.array([0.5, 0.9, 0.6])
    q = calibrated(s, p, [0, 2, 2], classes, cfg)
    assert q[0] == pytest.approx(0.8)  # no coefficients: the voting score
    logit = lambda v: math.log(v / (1 - v))  # noqa: E731
    assert q[1] == pytest.approx(expit(2 * logit(0.8) + math.log(0.9) - 1.0))
    assert q[2] == pytest.approx(expit(2 * logit(0.3) + math.log(0.6) - 1.0))
    # monotone in the score
    assert q[1] > calibrated(np.array([0.7]), np.array([0.9]), [2], classes, cfg)[0]


def test_config_refuses_unknown_classes_and_bad_thresholds():
    data = DetectorConfig().model_dump(mode="json")
    data["calibration"] = {"thresholds": {"dog": 0.5}}
    with pytest.raises(ConfigError, match="dog"):
        config_from_mapping(DetectorConfig, data, "test.yaml")
    data["calibration"] = {"thresholds": {"person": 1.5}}
    with pytest.raises(ConfigError, match="thresholds"):
        config_from_mapping(DetectorConfig, data, "test.yaml")


def test_detector_publishes_above_operating_thresholds(tmp_path):
    from drow_detect.checkpoint import save_checkpoint
    from drow_detect.detection import Detection
    from drow_detect.detector import Detector
    from drow_detect.network import build_network

    cfg = DetectorConfig()
    path = save_checkpoint(tmp_path / "m.pt", build_network(cfg), cfg)
    det = Detector.load(path).with_calibration(
        CalibrationConfig(coefficients={"person": (1.0, 0.0, 0.0)},
                          thresholds={"person": 0.6, "walker": 0.2}))
    dets = [Detection(1, 0, 0.7, "person"), Detection(2, 0, 0.5, "person"),
            Detection(3, 0, 0.3, "walker"), Detection(4, 0, 0.1, "wheelchair")]
    assert [d.x for d in det.published(dets)] == [1, 3, 4]
    # the calibration travels with the checkpoint
    back = Detector.load(save_checkpoint(tmp_path / "c.pt", det.model, det.config))
    assert back.config.calibration.thresholds == {"person": 0.6, "walker": 0.2}


def test_a_calibration_that_falls_with_the_score_is_refused():
    from pydantic import ValidationError
    with pytest.raises(ValidationError, match=r"a and b must be >= 0.*'walker': \(-0.5, 1.0\)"):
        CalibrationConfig(coefficients={"person": (1.0, 0.0, 0.0), "walker": (-0.5, 1.0, 0.0)})
    with pytest.raises(ValidationError, match="a and b must be >= 0"):
        CalibrationConfig(coefficients={"person": (1.0, -0.1, 0.0)})
