"""A laser's field of view in the tracker: what a scan cannot see, it does not miss."""

import math

import numpy as np

from drow_track.tracker import Tracker
from drow_track.types import Detection, FieldOfView, TrackStatus


def test_contains_by_hand():
    # a laser at (1, 0) looking along +y, beams -90..+90 deg, 5 m
    fov = FieldOfView(1.0, 0.0, math.pi / 2, -math.pi / 2, math.pi / 2, 5.0, margin_m=0.0)
    pts = np.array([[1.0, 3.0],    # straight ahead: in
                    [1.0, -3.0],   # behind: out
                    [4.0, 0.5],    # to the right, just in front: in
                    [1.0, 6.0],    # beyond the range: out
                    [-2.0, 0.1]])  # to the left, just in front: in
    assert fov.contains(pts).tolist() == [True, False, True, False, True]
    # either order of the angles (a negative increment), the same fan
    flipped = FieldOfView(1.0, 0.0, math.pi / 2, math.pi / 2, -math.pi / 2, 5.0, margin_m=0.0)
    assert flipped.contains(pts).tolist() == fov.contains(pts).tolist()
    # a margin lets a track just outside the edge in
    edge = np.array([[1.2, -0.1]])
    assert not fov.contains(edge)[0]
    assert FieldOfView(1.0, 0.0, math.pi / 2, -math.pi / 2, math.pi / 2, 5.0).contains(edge)[0]
    # a full circle: every direction
    full = FieldOfView(0.0, 0.0, 0.0, -math.pi, math.pi, 10.0, margin_m=0.0)
    assert full.contains(np.array([[-3.0, 0.0], [0.0, -3.0]])).all()


def test_brute_force_agrees_with_contains():
    """Against an independent check: the angle of each point inside [lo, hi] after wrapping."""
    rng = np.random.default_rng(0)
    for _ in range(50):
        h, lo, width = rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, 0), rng.uniform(0.2, 5.5)
        fov = FieldOfView(0.5, -0.5, h, lo, lo + width, 8.0, margin_m=0.0)
        pts = rng.uniform(-10, 10, (200, 2))
        rel = pts - [0.5, -0.5]
        r = np.hypot(*rel.T)
        a = np.arctan2(rel[:, 1], rel[:, 0]) - h
        inside = ((a - lo) % (2 * np.pi)) <= width
        expected = inside & (r <= 8.0)
        assert (fov.contains(pts) == expected).mean() > 0.99  # up to float ties at the edges


def _two_lasers(with_fov: bool):
    """A standing person seen only by the front laser; the back laser's scans come between."""
    tr = Tracker()
    front = FieldOfView(0.0, 0.0, 0.0, -1.9, 1.9, 20.0)
    back = FieldOfView(0.0, 0.0, math.pi, -1.9, 1.9, 20.0)
    out = None
    for k in range(30):
        t = 0.04 * k
        if k % 2 == 0:
            out = tr.step(t, [Detection(3.0, 0.0, 0.9, {"person": 0.9})], source="front",
                          field_of_view=front if with_fov else None)
        else:
            out = tr.step(t, [], source="back", field_of_view=back if with_fov else None)
    return out


def test_a_scan_of_another_laser_is_not_a_miss():
    seen = _two_lasers(with_fov=True)
    assert len(seen) == 1 and seen[0].status is TrackStatus.CONFIRMED and seen[0].misses == 0
    blind = _two_lasers(with_fov=False)  # without the fields of view: every back scan misses it
    assert len(blind) == 1 and blind[0].misses >= 14
    assert blind[0].status is TrackStatus.COASTING
    assert seen[0].confidence >= blind[0].confidence


def test_a_track_nobody_can_see_still_ages_out():
    tr = Tracker()
    front = FieldOfView(0.0, 0.0, 0.0, -1.0, 1.0, 20.0)
    for k in range(10):
        tr.step(0.08 * k, [Detection(3.0, 0.0, 0.9, {"person": 0.9})], field_of_view=front)
    behind = FieldOfView(0.0, 0.0, math.pi, -1.0, 1.0, 20.0)  # the laser turned away
    out = []
    for k in range(10, 200):
        out = tr.step(0.08 * k, [], field_of_view=behind)
    assert out == []  # deleted by elapsed time, although no scan "missed" it
