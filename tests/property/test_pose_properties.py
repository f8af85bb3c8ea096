"""Properties of `drow_detect.poses` against the homogeneous-matrix form of SE(2): composition is
the matrix product (so associative, with `relative` its inverse), moving points is the matrix on
homogeneous points, and interpolation between two poses stays on the segment and turns along the
shorter arc."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from drow_detect.poses import compose, interpolate, relative, transform_points, wrap_angle
from tests.data.test_poses import assert_same_pose, matrix, pose_of
from tests.property.twice import fast_and_slow

coords = st.floats(-100, 100, allow_nan=False)
poses = st.tuples(coords, coords, st.floats(-20, 20, allow_nan=False))
points = st.lists(st.tuples(coords, coords), max_size=8).map(
    lambda p: np.array(p, dtype=np.float64).reshape(-1, 2))


def check_algebra(a: tuple, b: tuple, c: tuple) -> None:
    assert_same_pose(compose(a, b), pose_of(matrix(a) @ matrix(b)), atol=1e-7)
    assert_same_pose(relative(a, b), pose_of(np.linalg.inv(matrix(a)) @ matrix(b)), atol=1e-7)
    assert_same_pose(compose(compose(a, b), c), compose(a, compose(b, c)), atol=1e-7)
    assert_same_pose(relative(a, compose(a, b)), b, atol=1e-7)


test_pose_algebra, test_pose_algebra_slow = fast_and_slow(poses, poses, poses, fast=80)(
    check_algebra)


def check_points(a: tuple, b: tuple, xy: np.ndarray) -> None:
    hom = np.c_[xy, np.ones(len(xy))].T
    np.testing.assert_allclose(transform_points(a, xy), (matrix(a) @ hom).T[:, :2], atol=1e-7)
    np.testing.assert_allclose(transform_points(compose(a, b), xy),
                               transform_points(a, transform_points(b, xy)), atol=1e-6)
    back = transform_points(relative(a, (0.0, 0.0, 0.0)), transform_points(a, xy))
    np.testing.assert_allclose(back, xy, atol=1e-7)


test_pose_points, test_pose_points_slow = fast_and_slow(poses, poses, points, fast=80)(
    check_points)


def check_interpolation(a: tuple, b: tuple, frac: float) -> None:
    """Between two samples: the position on the segment at `frac`, the heading `frac` of the
    shorter turn from a's to b's (the samples' headings unwrapped, as the callers do)."""
    turn = wrap_angle(b[2] - a[2])
    samples = np.array([a, (b[0], b[1], a[2] + turn)])
    x, y, phi = interpolate(np.array([0.0, 1.0]), samples, frac)
    np.testing.assert_allclose((x, y), (a[0] + frac * (b[0] - a[0]), a[1] + frac * (b[1] - a[1])),
                               atol=1e-9)
    assert abs(wrap_angle(phi - (a[2] + frac * turn))) < 1e-9
    assert -math.pi <= phi <= math.pi


test_pose_interpolation, test_pose_interpolation_slow = fast_and_slow(
    poses, poses, st.floats(0, 1), fast=80)(check_interpolation)
