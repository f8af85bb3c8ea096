"""Odometry as it arrives: a short buffer of base poses, interpolated at each scan's stamp.

Offline, `drow_detect.data.odometry.OdometryTrack` holds a whole recording; a running pipeline
only has what arrived so far. This buffer keeps the last few seconds, interpolates linearly
(heading along the shorter arc, `drow_detect.poses.interpolate`), and says why it cannot give a
pose rather than guessing: a stamp before the buffer, after the latest pose by more than the
tolerance (odometry late or stopped), or inside a gap. A pose that moves or turns too far from
the previous one is a jump: `add` reports it and the buffer restarts from it, so nothing
interpolates across the jump.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from drow_detect.poses import Pose, check_pose, interpolate, unwrap_angle
from fusion.config import OdometryConfig


HOLD_S = 60.0
"""The longest a held scan keeps the poses it needs from being forgotten (s): a bound on the
buffer (3,000 poses at 50 Hz) when the lasers stopped while odometry goes on."""


class OdometryBuffer:
    """Base poses (x, y, phi) in the odometry frame at increasing stamps."""

    def __init__(self, cfg: OdometryConfig, keep_s: float = 5.0) -> None:
        self.cfg, self.keep_s = cfg, keep_s
        self._t: deque[float] = deque()
        self._p: deque[tuple[float, float, float]] = deque()  # phi unwrapped along the buffer

    def __len__(self) -> int:
        return len(self._t)

    @property
    def latest(self) -> float | None:
        """Stamp of the newest pose (None: empty)."""
        return self._t[-1] if self._t else None

    def clear(self) -> None:
        self._t.clear()
        self._p.clear()

    def add(self, stamp: float, pose: Pose, keep_from: float = math.inf
            ) -> tuple[bool, str | None]:
        """Append a pose. Returns (jumped, why): (False, None) when it simply extends the
        buffer; (False, why) when it was not appended (out of order, repeated); (True, why) when
        the buffer restarted from it (a jump: 'moves 2.3 m ...'). ValueError for NaN/inf.
        Poses older than `keep_s` before the newest go, except those a scan still held at
        `keep_from` needs (odometry that goes on after a gap in the data while the scans from
        before it wait), for at most HOLD_S."""
        x, y, phi = check_pose(pose, "odometry pose")
        if not math.isfinite(stamp):
            return False, f"stamp {stamp} is not finite"
        if self._t and stamp <= self._t[-1]:
            return False, (f"out of order (stamp {stamp:.6f} after {self._t[-1]:.6f})"
                           if stamp < self._t[-1] else f"repeats stamp {stamp:.6f}")
        reason = None
        if self._t:
            lx, ly, lphi = self._p[-1]
            phi = unwrap_angle(phi, lphi)
            moved, turned = math.hypot(x - lx, y - ly), abs(phi - lphi)
            if moved > self.cfg.max_jump_m:
                reason = f"moves {moved:.2f} m between stamps {self._t[-1]:.6f} and {stamp:.6f}"
            elif math.degrees(turned) > self.cfg.max_turn_deg:
                reason = (f"turns {math.degrees(turned):.1f} deg between stamps "
                          f"{self._t[-1]:.6f} and {stamp:.6f}")
            if reason is not None:
                self.clear()
        self._t.append(stamp)
        self._p.append((x, y, phi))
        while len(self._t) > 2 and self._t[-1] - self._t[1] > self.keep_s and (
                self._t[1] <= keep_from or self._t[-1] - self._t[1] > HOLD_S):
            self._t.popleft()
            self._p.popleft()
        return reason is not None, reason

    def pose_at(self, stamp: float) -> tuple[Pose | None, str]:
        """(pose, '') at `stamp`, or (None, why not)."""
        if not self._t:
            return None, "no odometry yet"
        tol, t = self.cfg.tolerance_s, np.asarray(self._t)
        if stamp < t[0] - tol:
            return None, f"stamp {stamp:.6f} is before the buffered odometry ({t[0]:.6f})"
        if stamp > t[-1] + tol:
            return None, (f"no odometry at stamp {stamp:.6f} (latest {t[-1]:.6f}: late or "
                          f"stopped)")
        k = int(np.searchsorted(t, stamp, side="right"))
        if 0 < k < len(t) and t[k] - t[k - 1] > self.cfg.max_gap_s and t[k - 1] != stamp:
            return None, f"odometry has a gap from {t[k - 1]:.6f} to {t[k]:.6f}"
        return interpolate(t, np.asarray(self._p), stamp), ""

    def ready_for(self, stamp: float) -> bool:
        """Whether the buffer can decide about `stamp` (odometry has reached past it)."""
        return bool(self._t) and self._t[-1] >= stamp
