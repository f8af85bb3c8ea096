"""Odometry as a time series of planar poses, interpolated at scan stamps.

DESIGN.md: detections (and, for temporal models, past scans) are moved with the odometry pose
interpolated at the scan's stamp. Positions are interpolated linearly, the heading along the
shorter arc (the series is unwrapped first; `drow_detect.poses.interpolate`).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from drow_detect.poses import Pose, interpolate


class OdometryError(ValueError):
    """Odometry that cannot give a pose where one is needed; the message says where."""


class OdometryTrack:
    """Poses (x, y, phi) at increasing stamps; `at(t)` interpolates.

    `source` names the file (and topic) for messages. A stamp outside the covered span by more
    than `tolerance_s`, or between two poses more than `max_gap_s` apart, is an error, not an
    extrapolation or a guess across the gap.
    """

    def __init__(self, stamps: Iterable[float], poses: Iterable[tuple[float, float, float]],
                 source: str, tolerance_s: float = 0.1, max_gap_s: float = 1.0) -> None:
        t = np.asarray(list(stamps), dtype=np.float64)
        p = np.asarray(list(poses), dtype=np.float64).reshape(-1, 3)
        if t.size == 0:
            raise OdometryError(f"{source}: no odometry")
        if t.size != p.shape[0]:
            raise OdometryError(f"{source}: {t.size} stamps for {p.shape[0]} poses")
        if not (np.isfinite(t).all() and np.isfinite(p).all()):
            raise OdometryError(f"{source}: non-finite odometry")
        order = np.argsort(t, kind="stable")
        t, p = t[order], p[order]
        keep = np.concatenate([[True], np.diff(t) > 0])  # repeated stamps: the first one
        self.stamps, self.source, self.tolerance_s = t[keep], source, tolerance_s
        self.max_gap_s = max_gap_s
        self._poses = np.asfortranarray(p[keep])  # columns contiguous for np.interp
        self._poses[:, 2] = np.unwrap(self._poses[:, 2])

    def __len__(self) -> int:
        return int(self.stamps.size)

    def at(self, stamp: float) -> Pose:
        """The pose at `stamp` (linear interpolation; within the tolerance of an end: the end)."""
        t0, t1 = float(self.stamps[0]), float(self.stamps[-1])
        if not (t0 - self.tolerance_s <= stamp <= t1 + self.tolerance_s):
            raise OdometryError(f"{self.source}: no odometry at stamp {stamp:.6f} (odometry "
                                f"covers {t0:.6f} to {t1:.6f})")
        k = int(np.searchsorted(self.stamps, stamp))
        if 0 < k < len(self.stamps) and self.stamps[k] - self.stamps[k - 1] > self.max_gap_s:
            raise OdometryError(f"{self.source}: no odometry at stamp {stamp:.6f} (a gap from "
                                f"{self.stamps[k - 1]:.6f} to {self.stamps[k]:.6f})")
        return interpolate(self.stamps, self._poses, stamp)

    @classmethod
    def from_drow(cls, rows: np.ndarray, source: str) -> "OdometryTrack":
        """From a DROW `.odom2` array (seq, t, x, y, phi)."""
        rows = np.asarray(rows, dtype=np.float64).reshape(-1, 5)
        return cls(rows[:, 1], rows[:, 2:5], source)
