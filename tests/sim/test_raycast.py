"""Ray-cast distances against hand-computed geometry."""

import math

import numpy as np
import pytest

from evaluation.sim.raycast import BeamGeometry, cast

NO_C = np.zeros((0, 3))
NO_S = np.zeros((0, 4))
S300 = BeamGeometry(450, math.radians(-112.25), math.radians(0.5), 29.95)


def test_wall_perpendicular_and_oblique_beams():
    # wall x = 2 (from y = -10 to 10): beam at angle a hits at 2 / cos(a) while |a| < atan(5)
    h = cast(S300, 0.0, 0.0, 0.0, NO_C, np.array([[2.0, -10.0, 2.0, 10.0]]))
    a = S300.angles
    expect = np.where(np.abs(a) < math.atan2(10.0, 2.0), 2.0 / np.cos(a), np.inf)
    expect[expect > S300.range_max] = np.inf
    np.testing.assert_allclose(h.dist, expect, rtol=1e-12)
    i0 = int(np.argmin(np.abs(a)))
    assert h.prim[i0] == 0
    assert h.cos_inc[i0] == pytest.approx(math.cos(a[i0]))
    # the beam at 60 deg meets the wall at 4 m, incidence cos 0.5
    i60 = int(np.argmin(np.abs(a - math.radians(60.0))))
    assert h.dist[i60] == pytest.approx(2.0 / math.cos(a[i60]))


def test_pose_moves_and_rotates_the_fan():
    # laser at (1, 1) facing +y; wall y = 4 -> straight ahead 3 m; beam 30 deg left -> 3 / cos 30
    g = BeamGeometry(3, math.radians(-30.0), math.radians(30.0), 29.95)
    h = cast(g, 1.0, 1.0, math.pi / 2, NO_C, np.array([[-10.0, 4.0, 10.0, 4.0]]))
    slant = 3.0 / math.cos(math.radians(30.0))
    np.testing.assert_allclose(h.dist, [slant, 3.0, slant], rtol=1e-12)


def test_circle_distance():
    # circle at (3, 0) radius 0.5: the central beam hits at 2.5; a beam at angle a hits at
    # t - sqrt(t^2 - (9 - 0.25)) with t = 3 cos a; beams beyond asin(0.5 / 3) miss
    g = BeamGeometry(41, math.radians(-20.0), math.radians(1.0), 29.95)
    h = cast(g, 0.0, 0.0, 0.0, np.array([[3.0, 0.0, 0.5]]), NO_S)
    a = g.angles
    t = 3.0 * np.cos(a)
    disc = t * t - (9.0 - 0.25)
    expect = np.where(disc >= 0, t - np.sqrt(np.maximum(disc, 0)), np.inf)
    np.testing.assert_allclose(h.dist, expect, rtol=1e-12)
    assert h.dist[20] == pytest.approx(2.5)
    assert np.isfinite(h.dist).sum() == 2 * int(math.degrees(math.asin(0.5 / 3.0))) + 1
    assert h.cos_inc[20] == pytest.approx(1.0)


def test_occluded_object():
    # a circle at 2 m occludes part of a wall at 5 m and all of a small circle behind it
    g = BeamGeometry(61, math.radians(-30.0), math.radians(1.0), 29.95)
    circles = np.array([[2.0, 0.0, 0.3], [4.0, 0.0, 0.2]])
    h = cast(g, 0.0, 0.0, 0.0, circles, np.array([[5.0, -10.0, 5.0, 10.0]]))
    assert h.dist[30] == pytest.approx(1.7)
    assert not (h.prim == 1).any()  # the rear circle is fully hidden (asin(.2/4) < asin(.3/2))
    covered = np.abs(g.angles) <= math.asin(0.3 / 2.0) - 1e-9
    assert (h.prim[covered] == 0).all()
    rest = np.abs(g.angles) > math.asin(0.3 / 2.0) + 1e-9
    assert (h.prim[rest] == 2).all()
    np.testing.assert_allclose(h.dist[rest], 5.0 / np.cos(g.angles[rest]), rtol=1e-12)


def test_negative_increment():
    # beams from +45 deg to -45 deg (real scanners publish this): the left wall y = 1 is hit
    # by the first beams, the right wall y = -2 by the last ones
    g = BeamGeometry(91, math.radians(45.0), math.radians(-1.0), 29.95)
    segs = np.array([[0.0, 1.0, 10.0, 1.0], [0.0, -2.0, 10.0, -2.0]])
    h = cast(g, 0.0, 0.0, 0.0, NO_C, segs)
    a = g.angles
    expect = np.where(a > 0, 1.0 / np.sin(np.abs(a) + 1e-300), 2.0 / np.sin(np.abs(a) + 1e-300))
    reach = np.where(a > 0, np.hypot(10.0, 1.0), np.hypot(10.0, 2.0))
    expect = np.where(expect <= reach, expect, np.inf)
    np.testing.assert_allclose(h.dist, expect, rtol=1e-9)
    assert h.dist[0] == pytest.approx(math.sqrt(2.0))
    assert h.dist[-1] == pytest.approx(2.0 * math.sqrt(2.0))
    assert h.prim[0] == 0 and h.prim[-1] == 1


def test_full_circle_scanner_sees_behind_across_the_seam():
    # 360 beams from 0 deg; a circle straight behind (bearing 180 deg, straddling the seam if the
    # fan started at -180) and a wall ahead
    g = BeamGeometry(360, -math.pi, math.radians(1.0), 29.95)
    h = cast(g, 0.0, 0.0, 0.0, np.array([[-3.0, 0.0, 0.5]]), np.array([[2.0, -1.0, 2.0, 1.0]]))
    assert h.dist[0] == pytest.approx(2.5)  # beam 0 is at -180 deg
    assert h.dist[359] == pytest.approx(3.0 * math.cos(math.radians(1)) - math.sqrt(
        9 * math.cos(math.radians(1)) ** 2 - 8.75))
    assert h.dist[180] == pytest.approx(2.0)


def test_range_limit_and_transmission():
    g = BeamGeometry(11, math.radians(-5.0), math.radians(1.0), 4.0)
    segs = np.array([[1.0, -1.0, 1.0, 1.0], [5.0, -5.0, 5.0, 5.0]])
    h = cast(g, 0.0, 0.0, 0.0, NO_C, segs[1:])
    assert np.isinf(h.dist).all() and (h.prim == -1).all()  # beyond range_max
    rng = np.random.default_rng(0)
    # the first segment is "glass" that always lets the beam through: the beams meet nothing
    h = cast(g, 0.0, 0.0, 0.0, NO_C, segs, transmit_p=np.array([0.999999, 0.0]), rng=rng)
    assert np.isinf(h.dist).all()
    h = cast(g, 0.0, 0.0, 0.0, NO_C, segs, transmit_p=np.array([0.0, 0.0]), rng=rng)
    np.testing.assert_allclose(h.dist, 1.0 / np.cos(g.angles))
