import math

import numpy as np

from drow_detect.data.ground_truth import Annotations
from drow_detect.targets import offsets_to_xy, polar_to_offsets, window_targets

RADIUS = {"wheelchair": 0.6, "walker": 0.4, "person": 0.35}


def test_offsets_round_trip():
    rng = np.random.default_rng(0)
    r, phi = rng.uniform(0.2, 20, 500), rng.uniform(-np.pi, np.pi, 500)
    r_o, phi_o = rng.uniform(0.2, 20, 500), rng.uniform(-np.pi, np.pi, 500)
    off = polar_to_offsets(r, phi, r_o, phi_o)
    xy = offsets_to_xy(r, phi, off)
    np.testing.assert_allclose(xy, np.stack([r_o * np.cos(phi_o), r_o * np.sin(phi_o)], 1),
                               atol=1e-9)


def test_per_class_offsets_give_each_class_pair_its_own_point():
    rng = np.random.default_rng(1)
    r, phi = rng.uniform(0.2, 20, 50), rng.uniform(-np.pi, np.pi, 50)
    off = rng.normal(0, 0.5, (50, 3, 2))
    xy = offsets_to_xy(r, phi, off)
    assert xy.shape == (50, 3, 2)
    for c in range(3):
        np.testing.assert_array_equal(xy[:, c], offsets_to_xy(r, phi, off[:, c]))


def test_offset_frame():
    # object straight behind the beam's point along the ray: dx = 0, dy = distance
    np.testing.assert_allclose(polar_to_offsets(2.0, 0.3, 2.5, 0.3), [0.0, 0.5], atol=1e-12)
    # object to the left (counter-clockwise) of the ray: dx > 0
    assert polar_to_offsets(2.0, 0.0, 2.0, 0.1)[0] > 0


def test_labels_closest_centre_within_class_radius():
    phi = np.zeros(4)
    r = np.array([3.0, 5.0, 7.0, 9.0])
    ann = Annotations(0, {"wheelchair": np.array([[3.5, 0.0], [9.0, 0.0]]),   # 0.5 m, 0 m away
                          "walker": np.array([[5.5, 0.0], [8.8, 0.0]]),       # 0.5 m (> 0.4), 0.2 m
                          "person": np.zeros((0, 2))})
    labels, off = window_targets(r, phi, ann, ("wheelchair", "walker", "person"), RADIUS)
    assert labels.tolist() == [1, 0, 0, 1]
    np.testing.assert_allclose(off[0], [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(off[1:3], 0.0)
    np.testing.assert_allclose(off[3], [0.0, 0.0], atol=1e-12)
    # closer walker wins over a wheelchair within radius
    ann2 = Annotations(1, {"wheelchair": np.array([[3.5, 0.0]]), "walker": np.array([[3.1, 0.0]])})
    labels, off = window_targets(r[:1], phi[:1], ann2, ("wheelchair", "walker"), RADIUS)
    assert labels.tolist() == [2]
    np.testing.assert_allclose(off[0], [0.0, 0.1], atol=1e-12)
    # a class not in the configured set is ignored
    labels, _ = window_targets(r[:1], phi[:1], ann2, ("walker",), RADIUS)
    assert labels.tolist() == [1]


def test_targets_invert_to_annotations():
    angles = np.radians(np.linspace(-30, 30, 121))
    centre = (4.0, math.radians(5.0))
    r = np.full_like(angles, 6.0)
    near = np.abs(angles - centre[1]) < 0.05
    r[near] = 3.8
    ann = Annotations(0, {"walker": np.array([centre])})
    labels, off = window_targets(r, angles, ann, ("wheelchair", "walker"), RADIUS)
    assert labels[near].tolist() == [2] * near.sum() and labels[~near].sum() == 0
    xy = offsets_to_xy(r[near], angles[near], off[near])
    np.testing.assert_allclose(xy, np.tile(ann.xy("walker"), (near.sum(), 1)), atol=1e-9)
