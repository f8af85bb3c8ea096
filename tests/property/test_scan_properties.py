"""Properties of `Scan` construction (drow_detect/scan.py): any ranges, any geometry.

A scan is refused with a ValueError exactly when its geometry is impossible (no beams, a
non-finite or zero increment, more than 360 deg, not 0 <= range_min < range_max, a non-finite
angle_min/range_min/stamp); any reading is accepted, and `valid` excludes every NaN, inf, 0,
negative and out-of-range one.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from drow_detect.scan import (DROW_ANGLE_INCREMENT, DROW_ANGLE_MIN, DROW_N_BEAMS, DROW_NO_RETURN,
                              DROW_RANGE_MAX, DROW_RANGE_MIN, Scan)
from tests.property.twice import fast_and_slow

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 5e-324, 1e-300, 1e300,
           1.7976931348623157e308, DROW_NO_RETURN, DROW_RANGE_MAX, DROW_RANGE_MIN]
readings = st.one_of(st.floats(0.0, 40.0), st.sampled_from(SPECIAL), st.floats())
ranges = hnp.arrays(np.float64, st.integers(0, 2000), elements=readings, fill=readings)


def increments() -> st.SearchStrategy[float]:
    """Mostly plausible increments (either sign, up to 180 deg), some extreme."""
    plausible = st.tuples(st.floats(1e-6, math.pi), st.sampled_from([1.0, -1.0])).map(
        lambda m_s: m_s[0] * m_s[1])
    return st.one_of(plausible, st.sampled_from(
        [0.0, -0.0, DROW_ANGLE_INCREMENT, -DROW_ANGLE_INCREMENT, 2 * math.pi, -2 * math.pi,
         5e-324, math.nan, math.inf, -math.inf]), st.floats())


floats_or_special = st.one_of(st.floats(-10.0, 10.0), st.floats(),
                              st.sampled_from([0.0, math.inf, -math.inf, math.nan]))
range_limits = st.tuples(
    st.one_of(st.floats(0.0, 1.0), st.floats(), st.sampled_from([0.0, -0.0, -1.0, math.nan])),
    st.one_of(st.floats(1.0, 100.0), st.floats(), st.sampled_from([math.inf, math.nan, 0.0])))


def refusal(n: int, angle_min: float, inc: float, rmin: float, rmax: float, stamp: float
            ) -> str | None:
    """What the documented rules say about this geometry: None (a scan) or the error text."""
    if n == 0:
        return "non-empty 1-D array"
    for name, v in (("angle_min", angle_min), ("angle_increment", inc), ("range_min", rmin),
                    ("stamp", stamp)):
        if not math.isfinite(v):
            return f"Scan.{name} must be finite"
    if inc == 0.0:
        return "non-zero"
    if abs(inc) * (n - 1) > 2 * math.pi + 1e-6:
        return "more than 360 deg"
    if not (rmin >= 0.0 and rmax > rmin):
        return "0 <= range_min < range_max"
    return None


def check_scan(r: np.ndarray, angle_min: float, inc: float, limits: tuple[float, float],
               stamp: float) -> None:
    rmin, rmax = limits
    expected = refusal(r.size, angle_min, inc, rmin, rmax, stamp)
    original = r.copy()
    try:
        scan = Scan(original, angle_min, inc, rmin, rmax, stamp, "laser", 7)
    except ValueError as exc:
        assert expected is not None, f"refused a valid scan: {exc}"
        assert expected in str(exc)
        return
    assert expected is None, f"accepted a scan that should be refused ({expected})"
    n = r.size
    # the ranges: a read-only float64 copy, every reading kept as given
    assert scan.ranges.dtype == np.float64 and scan.n_beams == n
    assert not scan.ranges.flags.writeable
    original[:] = 1.0  # the scan kept its own copy
    assert np.array_equal(scan.ranges, r, equal_nan=True)
    # valid: finite, > 0 and inside [range_min, range_max]; nothing else
    valid = scan.valid
    assert valid.dtype == bool and valid.shape == (n,)
    for i, v in enumerate(r.tolist()):
        ok = math.isfinite(v) and v > 0.0 and rmin <= v <= rmax
        assert bool(valid[i]) == ok, (i, v, rmin, rmax)
    bad = ~np.isfinite(r) | (r <= 0) | (r < rmin) | (r > rmax)
    assert not np.any(valid & bad)
    # derived values are finite where they should be
    angles = scan.angles
    assert angles.shape == (n,) and np.all(np.isfinite(angles)) and not angles.flags.writeable
    assert angles[0] == angle_min and scan.angle_max == pytest.approx(angles[-1], rel=1e-12,
                                                                      abs=1e-9)
    filled = scan.filled(DROW_NO_RETURN)
    assert np.all(np.isfinite(filled)) and np.all(filled[~valid] == DROW_NO_RETURN)
    assert np.array_equal(filled[valid], r[valid])
    pts = scan.points()
    assert pts.shape == (int(valid.sum()), 2) and np.all(np.isfinite(pts))
    all_pts = scan.points(only_valid=False)
    assert all_pts.shape == (n, 2)
    assert np.array_equal(np.isnan(all_pts).any(axis=1), ~valid)
    if abs(angle_min) < 1e3 and abs(inc) > 1e-9:  # every beam sees its own direction
        assert np.all(scan.in_view(angles))
    # equality and copies
    assert scan == scan and scan == scan.replace()
    assert scan.same_geometry(scan.replace(ranges=np.zeros(n)))
    assert scan.replace(stamp=stamp + 1.0) != scan


test_scan_construction, test_scan_construction_slow = fast_and_slow(
    ranges, floats_or_special, increments(), range_limits,
    st.one_of(st.floats(0, 2e9), st.sampled_from([math.nan, math.inf])), fast=60,
)(check_scan)


def _ros_message(r: np.ndarray, angle_min: float, inc: float, rmin: float, rmax: float,
                 sec: int, nanosec: int, angle_max: float) -> SimpleNamespace:
    stamp = SimpleNamespace(sec=sec, nanosec=nanosec)
    return SimpleNamespace(header=SimpleNamespace(stamp=stamp, frame_id="front"),
                           ranges=r.astype(np.float32), angle_min=angle_min, angle_max=angle_max,
                           angle_increment=inc, range_min=rmin, range_max=rmax)


def check_from_ros(r: np.ndarray, angle_min: float, inc: float, limits: tuple[float, float],
                   sec: int, nanosec: int, beams_off: float) -> None:
    """`Scan.from_ros` accepts what `Scan` accepts (float32 readings) with an `angle_max`
    within 1.5 increments of the last beam's angle and otherwise raises a ValueError naming
    the message's frame. `beams_off`: how far (in increments) the message's angle_max lies
    from the last beam's angle (kept at 0 where the geometry is too extreme for floats to say)."""
    rmin, rmax = limits
    with np.errstate(over="ignore", invalid="ignore"):
        last = angle_min + (r.size - 1) * inc
        plain = abs(angle_min) < 1e3 and 1e-9 < abs(inc) < 10 and math.isfinite(last)
        if not plain and math.isfinite(beams_off):
            beams_off = 0.0
        angle_max = last + beams_off * inc if math.isfinite(beams_off) else beams_off
        # readings beyond float32 become inf, as in a message
        msg = _ros_message(r, angle_min, inc, rmin, rmax, sec, nanosec, angle_max)
    expected = refusal(r.size, angle_min, inc, rmin, rmax, sec + 1e-9 * nanosec)
    if expected is None and not math.isfinite(beams_off):
        expected = "angle_max must be finite"
    elif expected is None and abs(beams_off) > 1.5:
        expected = f"but ranges has {r.size} (beams missing"
    try:
        scan = Scan.from_ros(msg, seq=3)
    except ValueError as exc:
        assert expected is not None and expected in str(exc)
        assert str(exc).startswith("LaserScan in frame 'front': ")
        return
    assert expected is None
    assert scan.frame_id == "front" and scan.seq == 3
    assert scan.stamp == pytest.approx(sec + 1e-9 * nanosec)
    r32 = np.asarray(msg.ranges, dtype=np.float64)
    assert np.array_equal(scan.ranges, r32, equal_nan=True)
    assert np.array_equal(scan.valid, np.isfinite(r32) & (r32 > 0) & (r32 >= rmin)
                          & (r32 <= rmax))


test_scan_from_ros, test_scan_from_ros_slow = fast_and_slow(
    hnp.arrays(np.float64, st.integers(0, 600), elements=readings, fill=readings),
    floats_or_special, increments(), range_limits, st.integers(0, 2**31 - 1),
    st.integers(0, 999_999_999),
    st.sampled_from([0.0, 1.0, -1.0, 1.4, -1.4, 1.6, -1.6, 3.0, -40.0, math.nan, math.inf]),
    fast=40,
)(check_from_ros)


def check_drow_geometry(r: np.ndarray) -> None:
    """`Scan.drow` takes exactly 450 readings, any values; 29.96 (no return) is never valid."""
    if r.shape != (DROW_N_BEAMS,):
        with pytest.raises(ValueError, match=f"a DROW scan has {DROW_N_BEAMS} beams"):
            Scan.drow(r)
        return
    scan = Scan.drow(r, stamp=1.5, seq=2)
    assert scan.angle_min == DROW_ANGLE_MIN and scan.n_beams == DROW_N_BEAMS
    assert scan.angle_max == pytest.approx(-DROW_ANGLE_MIN)
    assert not np.any(scan.valid & (r == DROW_NO_RETURN))
    assert np.array_equal(scan.valid, np.isfinite(r) & (r >= DROW_RANGE_MIN)
                          & (r <= DROW_RANGE_MAX))


test_drow_geometry, test_drow_geometry_slow = fast_and_slow(
    hnp.arrays(np.float64, st.one_of(st.just(DROW_N_BEAMS), st.integers(0, 900)),
               elements=readings, fill=readings), fast=30,
)(check_drow_geometry)
