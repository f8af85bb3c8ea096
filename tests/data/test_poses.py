"""`drow_detect.poses`, checked against 3x3 homogeneous matrices (the textbook form of SE(2))."""

import math

import numpy as np
import pytest

from drow_detect.poses import (IDENTITY, check_pose, compose, interpolate, relative,
                               transform_points, unwrap_angle, wrap_angle)


def matrix(p):
    """The homogeneous matrix of pose p: [[R(phi), t], [0, 0, 1]]."""
    c, s = math.cos(p[2]), math.sin(p[2])
    return np.array([[c, -s, p[0]], [s, c, p[1]], [0.0, 0.0, 1.0]])


def pose_of(m):
    return (m[0, 2], m[1, 2], math.atan2(m[1, 0], m[0, 0]))


def assert_same_pose(got, want, atol=1e-9):
    np.testing.assert_allclose(got[:2], want[:2], atol=atol)
    assert abs(wrap_angle(got[2] - want[2])) < atol


def random_poses(n, seed=0):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform([-20, -20, -7], [20, 20, 7])) for _ in range(n)]


def test_compose_is_the_matrix_product():
    poses = random_poses(60)
    for a, b in zip(poses[::2], poses[1::2]):
        assert_same_pose(compose(a, b), pose_of(matrix(a) @ matrix(b)))
    assert compose(IDENTITY, (1.0, 2.0, 0.3)) == (1.0, 2.0, 0.3)


def test_relative_is_the_inverse_times_the_other():
    poses = random_poses(60, seed=1)
    for a, b in zip(poses[::2], poses[1::2]):
        assert_same_pose(relative(a, b), pose_of(np.linalg.inv(matrix(a)) @ matrix(b)))
        assert_same_pose(compose(a, relative(a, b)), b)
    assert_same_pose(relative((1.0, 2.0, 0.5), (1.0, 2.0, 0.5)), IDENTITY, atol=1e-15)


def test_transform_points_is_the_matrix_on_homogeneous_points():
    rng = np.random.default_rng(2)
    pts = rng.uniform(-10, 10, (25, 2))
    for p in random_poses(10, seed=3):
        want = (matrix(p) @ np.c_[pts, np.ones(len(pts))].T).T[:, :2]
        np.testing.assert_allclose(transform_points(p, pts), want, atol=1e-9)
    assert transform_points((1.0, 2.0, 3.0), np.zeros((0, 2))).shape == (0, 2)
    # a quarter turn then one metre along x: one metre to the left of the frame's origin
    np.testing.assert_allclose(transform_points((2.0, 1.0, math.pi / 2), [(1.0, 0.0)]),
                               [[2.0, 2.0]], atol=1e-12)


def test_transform_points_of_a_composition_is_the_composition_of_transforms():
    pts = np.random.default_rng(4).uniform(-5, 5, (10, 2))
    a, b = random_poses(2, seed=5)
    np.testing.assert_allclose(transform_points(compose(a, b), pts),
                               transform_points(a, transform_points(b, pts)), atol=1e-9)


def test_interpolate_positions_linearly_and_the_heading_along_the_shorter_arc():
    t = np.array([0.0, 1.0, 3.0])
    p = np.array([[0.0, 0.0, math.pi - 0.1], [2.0, 4.0, math.pi + 0.1], [2.0, 0.0, math.pi + 0.5]])
    x, y, phi = interpolate(t, p, 0.5)
    assert (x, y) == pytest.approx((1.0, 2.0))
    assert abs(wrap_angle(phi - math.pi)) < 1e-12  # through pi, not through 0
    assert -math.pi <= phi <= math.pi
    for k in range(3):  # at the samples: the samples (heading wrapped)
        assert_same_pose(interpolate(t, p, t[k]), tuple(p[k]), atol=1e-12)
    assert_same_pose(interpolate(t, p, 2.0), (2.0, 2.0, math.pi + 0.3), atol=1e-12)
    # outside the span: the end poses (callers refuse stamps too far out)
    assert_same_pose(interpolate(t, p, -1.0), tuple(p[0]))
    assert_same_pose(interpolate(t, p, 9.0), tuple(p[-1]))


def test_interpolation_agrees_with_the_matrix_path_between_two_poses():
    """Halfway between a and b is a composed with half of relative(a, b) when that move is a
    pure translation in a's frame (the heading does not change)."""
    a = (1.0, -2.0, 0.7)
    b = compose(a, (3.0, 1.0, 0.0))
    half = compose(a, (1.5, 0.5, 0.0))
    assert_same_pose(interpolate(np.array([0.0, 2.0]), np.array([a, b]), 1.0), half)


def test_wrap_and_unwrap():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-0.25) == -0.25
    # unwrapped against the previous heading: continuous across +-pi
    assert unwrap_angle(-math.pi + 0.1, math.pi - 0.1) == pytest.approx(math.pi + 0.1)
    assert unwrap_angle(0.2, 4 * math.pi) == pytest.approx(4 * math.pi + 0.2)
    headings = np.array([3.0, -3.1, -2.9, 3.1, 2.9])
    out = [headings[0]]
    for h in headings[1:]:
        out.append(unwrap_angle(h, out[-1]))
    np.testing.assert_allclose(out, np.unwrap(headings), atol=1e-12)


def test_check_pose():
    assert check_pose([1, 2, 3]) == (1.0, 2.0, 3.0)
    assert all(isinstance(v, float) for v in check_pose(np.array([1, 2, 3])))
    with pytest.raises(ValueError, match=r"mount must be \(x, y, phi\), got 2 values"):
        check_pose((1.0, 2.0), "mount")
    with pytest.raises(ValueError, match="odometry pose must be finite"):
        check_pose((0.0, math.inf, 0.0), "odometry pose")
