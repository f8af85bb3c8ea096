"""Planar poses and their algebra: the one home of the project's frame code (NumPy only).

A pose is ``(x, y, phi)``: metres, metres, radians counter-clockwise from x (REP-103), the pose
of a child frame in its parent (a laser on the robot base, the base in odom, the laser in odom).
`compose` chains poses (``a * b``), `relative` inverts one against another (``frm^-1 * to``),
`transform_points` moves points given in a pose's frame into its parent (``p' = t + R(phi) p``),
and `interpolate` gives the pose at a stamp between samples (positions linearly, the heading
along the shorter arc). The temporal detector (`drow_detect.temporal`), the odometry readers
(`drow_detect.data.odometry`, `fusion.odometry_buffer`) and the pipeline (`fusion`) use these;
drow_track never moves anything between frames (its detections come in odom).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

Pose = tuple[float, float, float]
"""A planar pose (x, y, phi): metres, metres, radians."""

IDENTITY: Pose = (0.0, 0.0, 0.0)
"""The pose of a frame in itself."""


def check_pose(pose: Sequence[float], what: str = "pose") -> Pose:
    """`pose` as a (x, y, phi) tuple of floats; a clear error for a wrong length or NaN/inf."""
    if len(pose) != 3:
        raise ValueError(f"{what} must be (x, y, phi), got {len(pose)} values")
    out = (float(pose[0]), float(pose[1]), float(pose[2]))
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} must be finite, got {out}")
    return out


def compose(a: Pose, b: Pose) -> Pose:
    """The pose ``a * b``: `b` given in the frame of `a`, expressed in `a`'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def relative(frm: Pose, to: Pose) -> Pose:
    """The pose of `to` in the frame of `frm` (``frm^-1 * to``)."""
    dx, dy = to[0] - frm[0], to[1] - frm[1]
    c, s = math.cos(frm[2]), math.sin(frm[2])
    return (c * dx + s * dy, -s * dx + c * dy, to[2] - frm[2])


def wrap_angle(phi: float) -> float:
    """`phi` in [-pi, pi] (the same direction)."""
    return math.remainder(phi, 2.0 * math.pi)


def unwrap_angle(phi: float, ref: float) -> float:
    """The angle of `phi`'s direction nearest to `ref` (``ref`` plus the shorter turn to `phi`):
    a heading series stays continuous when each new heading is unwrapped against the last."""
    return ref + math.remainder(phi - ref, 2.0 * math.pi)


def transform_points(pose: Sequence[float], xy: np.ndarray) -> np.ndarray:
    """Points (N, 2) given in the frame whose pose is `pose`, in that pose's parent frame:
    ``t + R(phi) p`` for every row."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.stack([pose[0] + c * xy[:, 0] - s * xy[:, 1],
                     pose[1] + s * xy[:, 0] + c * xy[:, 1]], axis=1)


def interpolate(stamps: np.ndarray, poses: np.ndarray, stamp: float) -> Pose:
    """The pose at `stamp` from poses (N, 3) at increasing `stamps` (N,), headings unwrapped
    (continuous along the series, e.g. `np.unwrap` or `unwrap_angle`): each coordinate
    linearly (`np.interp`: the end pose outside the span), the heading wrapped to [-pi, pi]."""
    x = float(np.interp(stamp, stamps, poses[:, 0]))
    y = float(np.interp(stamp, stamps, poses[:, 1]))
    phi = float(np.interp(stamp, stamps, poses[:, 2]))
    return (x, y, wrap_angle(phi))


def pose_in_tree(tree: Mapping[str, tuple[str, Pose]], base: str, frame: str) -> Pose | None:
    """The pose of `frame` in `base` through a transform tree (child -> (parent, pose of the
    child in the parent), as /tf_static gives it); None where `frame` does not hang under
    `base` (or the tree loops)."""
    pose: Pose = (0.0, 0.0, 0.0)
    node, hops = frame, 0
    while node != base:
        if node not in tree or hops > 32:
            return None
        parent, p = tree[node]
        pose = compose(p, pose)
        node, hops = parent, hops + 1
    return pose
