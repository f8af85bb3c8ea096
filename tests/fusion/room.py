"""A NumPy ray-cast room for scan-matching tests (mount estimate, laser odometry): an 8 x 6 m
room with a recess and three boxes, as wall segments, seen by lasers on a robot looping through
it. Independent of the project's simulator."""

import math

import numpy as np

from drow_detect.scan import Scan

# A room (8 x 6 m with a recess) and three boxes, as wall segments (x0, y0, x1, y1).
ROOM = [(-4, -3), (4, -3), (4, 1), (2.5, 1), (2.5, 3), (-4, 3)]
BOXES = [((-2.0, 1.2), 0.6), ((1.5, -1.8), 0.5), ((-2.8, -1.5), 0.4)]


def _segments() -> np.ndarray:
    segs = [(*ROOM[i], *ROOM[(i + 1) % len(ROOM)]) for i in range(len(ROOM))]
    for (cx, cy), h in BOXES:
        c = [(cx - h, cy - h), (cx + h, cy - h), (cx + h, cy + h), (cx - h, cy + h)]
        segs += [(*c[i], *c[(i + 1) % 4]) for i in range(4)]
    return np.array(segs, dtype=np.float64)


SEGMENTS = _segments()


def cast(pose, geom, rng, stamp, frame, noise=0.01, dropout=0.03, segments=SEGMENTS) -> Scan:
    """A scan from laser pose `pose` (world): nearest wall along each beam, Gaussian range
    noise, random no-returns (NaN) and the far end (inf) beyond 29 m."""
    angle_min, inc, n = geom
    a = pose[2] + angle_min + inc * np.arange(n)
    d = np.stack([np.cos(a), np.sin(a)], 1)
    p0, e = segments[:, :2], segments[:, 2:] - segments[:, :2]
    w = p0[None] - np.array(pose[:2])[None, None]
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[..., 0] * e[None, :, 1] - w[..., 1] * e[None, :, 0]) / den
        s = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / den
    t = np.where((np.abs(den) > 1e-12) & (t > 1e-6) & (s >= 0) & (s <= 1), t, np.inf)
    r = t.min(1) + rng.normal(0.0, noise, n)
    r[rng.random(n) < dropout] = np.nan
    r[r > 29.0] = np.inf
    return Scan(r, angle_min, inc, 0.05, 29.0, stamp, frame)


def robot_path(t: float):
    """A slow loop through the room (0.3 m/s, turning), the base pose in odom at time t."""
    return (-0.5 + 0.3 * t * math.cos(0.1 * t), 0.2 * math.sin(0.3 * t), 0.15 * t)
