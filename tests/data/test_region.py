"""Evaluation regions: `Region.contains` on hand-worked polygons, the `/ground_truth/region` MCAP
round trip, and the region of a real labelled recording."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from drow_detect.data.mcap_io import McapLog, McapLogWriter
from drow_detect.data.region import POLYGON_STAMPED, REGION_TOPIC, Region
from drow_detect.scan import Scan

# an L: the closed unit squares [0,2]x[0,1] and [0,1]x[1,2] (concave corner at (1, 1))
L_SHAPE = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]


def in_l_shape(x: float, y: float) -> bool:
    """Brute force: inside or on the edge of either closed rectangle of the L."""
    return (0 <= x <= 2 and 0 <= y <= 1) or (0 <= x <= 1 and 0 <= y <= 2)


def grid(lo: float = -0.5, hi: float = 2.5, step: float = 0.25) -> np.ndarray:
    v = np.arange(lo, hi + step / 2, step)  # exact multiples of 0.25: edges and vertices hit
    return np.array(list(itertools.product(v, v)))


@pytest.mark.parametrize("reverse", [False, True])  # counter-clockwise and clockwise
def test_square_contains_interior_and_edges(reverse):
    square = [(0, 0), (2, 0), (2, 2), (0, 2)]
    r = Region(np.array(square[::-1] if reverse else square, dtype=float))
    pts = grid()
    want = [(0 <= x <= 2 and 0 <= y <= 2) for x, y in pts]
    assert r.contains(pts).tolist() == want
    # hand-picked: centre, an edge midpoint, a vertex, just outside, far outside
    assert r.contains(np.array([[1, 1], [2, 1], [0, 0], [2.01, 1], [5, 5]])).tolist() == \
        [True, True, True, False, False]


@pytest.mark.parametrize("reverse", [False, True])
def test_concave_polygon_against_brute_force(reverse):
    r = Region(np.array(L_SHAPE[::-1] if reverse else L_SHAPE, dtype=float))
    pts = grid()
    got = r.contains(pts)
    want = np.array([in_l_shape(x, y) for x, y in pts])
    assert got.tolist() == want.tolist()
    # the notch of the L is outside, its concave corner and the edges into it are inside
    assert r.contains(np.array([[1.5, 1.5], [1.0, 1.0], [1.0, 1.5], [1.5, 1.0],
                                [1.01, 1.01]])).tolist() == [False, True, True, True, False]
    # random points away from the edges agree too
    rng = np.random.default_rng(1)
    rand = rng.uniform(-0.5, 2.5, (500, 2))
    far = np.array([min(abs(v - e) for v in p for e in (0, 1, 2)) > 1e-2 for p in rand])
    assert r.contains(rand[far]).tolist() == [in_l_shape(x, y) for x, y in rand[far]]


def test_contains_of_no_points_and_bad_polygons():
    r = Region(np.array(L_SHAPE, dtype=float))
    assert r.contains(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(ValueError, match="at least 3"):
        Region(np.array([[0, 0], [1, 1]], dtype=float))
    with pytest.raises(ValueError, match="finite"):
        Region(np.array([[0, 0], [1, np.nan], [0, 1]], dtype=float))


def write_region_log(path, region: Region | None, n: int = 3):
    with McapLogWriter(path) as w:
        for i in range(n):
            t = 50.0 + 0.1 * i
            w.write_scan("/scan", Scan.drow(np.full(450, 4.0), stamp=t, frame_id="laser"))
            if region is not None and i == 0:
                w.write(REGION_TOPIC, POLYGON_STAMPED,
                        region.to_message({"sec": 50, "nanosec": 0}), t)


def test_region_round_trip_through_mcap(tmp_path):
    region = Region(np.array([[0.0, 0.0], [4.83, -1.294], [5.0, 0.0], [4.83, 1.294]]), "laser")
    path = tmp_path / "r.mcap"
    write_region_log(path, region)
    log = McapLog(path)
    assert log.topics()[REGION_TOPIC].schema == POLYGON_STAMPED
    back = log.region()
    assert back is not None and back.frame_id == "laser"
    np.testing.assert_allclose(back.polygon, region.polygon, atol=1e-6)  # Point32: float32
    assert back.contains(np.array([[3.0, 0.0], [3.0, 2.0]])).tolist() == [True, False]
    # a log without the topic has no region
    write_region_log(tmp_path / "none.mcap", None)
    assert McapLog(tmp_path / "none.mcap").region() is None


def test_real_leigh_region_is_the_labelling_arc(realdata):
    path = realdata / "labelled" / "leigh_walking_person_3.mcap"
    if not path.is_file():
        pytest.skip(f"{path} not found (the labelled real recordings are not in ../shared)")
    log = McapLog(path)
    region = log.region()
    assert region is not None and region.frame_id == "right_laser"
    p = region.polygon
    # README: an arc of +-15 degrees out to 5 m, with its apex at the laser
    assert len(p) == 32 and np.allclose(p[0], 0.0)
    np.testing.assert_allclose(np.hypot(p[1:, 0], p[1:, 1]), 5.0, atol=1e-5)
    ang = np.degrees(np.arctan2(p[1:, 1], p[1:, 0]))
    assert (ang.min(), ang.max()) == (pytest.approx(-15.0, abs=1e-3), pytest.approx(15.0, abs=1e-3))
    pts = np.array([[3.0, 0.0], [4.9, 0.0], [3.0, 3.0 * math.tan(math.radians(20))], [5.5, 0.0],
                    [-1.0, 0.0]])
    assert region.contains(pts).tolist() == [True, True, False, False, False]
    # its labels were made inside the region: every one of them is in it
    frames = list(log.annotations())
    assert len(frames) == 175 and {fid for _, fid, _ in frames} == {"right_laser"}
    xy = np.concatenate([ann.xy("person") for _, _, ann in frames])
    assert len(xy) == 242 and region.contains(xy).all()
