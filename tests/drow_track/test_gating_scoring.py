import math

import numpy as np
import pytest

from drow_track.config import AssociationConfig
from drow_track.gating import gate, mahalanobis2
from drow_track.scoring import birth_score, confidence, hit_increment, miss_increment


def test_gate_hand_worked():
    x = np.array([[0.0, 0.0, 0.0, 0.0]])
    S = np.array([[[0.04, 0.0], [0.0, 0.25]]])  # sigma 0.2 m in x, 0.5 m in y
    z = np.array([[0.5, 0.0], [0.7, 0.0], [0.0, 0.9], [0.0, 1.2], [0.3, 0.6]])
    d2 = mahalanobis2(x, S, z)
    np.testing.assert_allclose(d2[0], [6.25, 12.25, 3.24, 5.76, 2.25 + 1.44])
    inside, _ = gate(x, S, z, chi2=9.21, euclid=1.0)
    # 0.7 m fails chi-square; 1.2 m passes chi-square (5.76) but fails the 1 m cap
    assert inside[0].tolist() == [True, False, True, False, True]


def test_gate_empty():
    inside, _ = gate(np.zeros((0, 4)), np.zeros((0, 2, 2)), np.zeros((3, 2)), 9.21, 1.0)
    assert inside.shape == (0, 3)


def test_llr_hand_worked():
    cfg = AssociationConfig(detection_prob=0.9, clutter_density=0.02, gate_chi2=9.21)
    S = np.diag([0.01, 0.01])
    d2 = 2.0
    loglik = -(d2 + math.log(np.linalg.det(2 * math.pi * S))) / 2
    expected = math.log(0.9 / 0.02) - (2.0 + math.log((2 * math.pi) ** 2 * 1e-4)) / 2
    assert float(hit_increment(np.array(loglik), cfg)) == pytest.approx(expected)
    assert expected == pytest.approx(3.8067 - 1.0 + 2.7673, abs=1e-3)
    p_g = 1 - math.exp(-9.21 / 2)
    assert float(miss_increment(cfg)) == pytest.approx(math.log(1 - 0.9 * p_g))
    assert cfg.gate_prob == pytest.approx(0.99, abs=1e-3)
    assert birth_score(cfg) == pytest.approx(math.log(cfg.birth_density / 0.02))


def test_confidence_in_unit_interval_and_monotone():
    c = confidence(np.array([-50.0, -1.0, 0.0, 3.0, 50.0]))
    assert ((c >= 0) & (c <= 1)).all() and np.all(np.diff(c) > 0) and c[2] == 0.5


def test_gate_any_model_passes_what_one_model_predicts():
    from drow_track.gating import gate_any_model

    # two models: one predicts (0, 0), the other (0, 0.3); sigma 0.1 m each
    x = np.array([[[0.0, 0.0, 0.0, 0.0], [0.0, 0.3, 0.0, 1.0]]])
    S = np.broadcast_to(np.eye(2) * 0.01, (1, 2, 2, 2))
    z = np.array([[0.0, 0.25], [0.0, -0.25], [0.0, 0.7], [2.0, 0.3]])
    inside = gate_any_model(x, S, z, chi2=9.21, euclid=1.0)
    assert inside[0].tolist() == [True, True, False, False]
    # the moment-matched gate at the midpoint with the models' mean covariance misses z[1]
    alone, _ = gate(np.array([[0.0, 0.15, 0.0, 0.5]]), S[:, 0], z, 9.21, 1.0)
    assert alone[0].tolist() == [True, False, False, False]
