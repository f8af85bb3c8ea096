"""Laser odometry: the robot's motion from one laser's scans, for logs and robots without wheel
odometry (`odometry.source: scan_match`).

Each scan's returns are matched by robust point-to-line ICP (`fusion.icp`) onto a reference
scan ("keyframe") of the same laser, starting from a constant-velocity prediction. A scan
becomes the new keyframe once the laser has moved `keyframe_m` or turned `keyframe_deg` from the
last one, so a standing robot matches every scan onto its first one and does not drift, and a
moving one drifts per keyframe, not per scan. The base pose follows from the laser's through its
mount (base = laser * mount^-1).

A match is refused, never guessed, when it does not converge, puts too few of the scan's returns
near the reference's, is fixed in one direction only (a featureless corridor), or implies an
implausible speed; the scan then gives no pose (`fusion.Pipeline` drops it, counted by the
reason). After `restart_after` refusals in a row the odometry restarts from the current scan at
the last pose it knew, and says so: the motion in between is unknown, so whoever uses the poses
must forget what it tracked (the pipeline does). A scan older than the last matched one is
refused too, but does not count towards a restart.

What it does not do: de-skew the scan it matches (its pose is the match of the whole sweep; a
robot at 0.5 m/s moves about 5 cm during a 7.5 Hz sweep; the pipeline places that laser's
detections with it and de-skews the other lasers' with the poses between) or close loops.
Moving people in view are outliers to the Huber weights and the gates; a scene that is mostly
moving people can pull the match.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from drow_detect.poses import IDENTITY, Pose, compose, relative, transform_points, wrap_angle
from drow_detect.scan import Scan
from fusion.config import ScanMatchConfig
from fusion.icp import IcpParams, Matchable, constraint, icp, matches, points_in_range


@dataclass(frozen=True)
class ScanMatchStep:
    """What one scan gave: the base pose in odom (None: refused), whether the odometry
    restarted at this scan, why a scan was refused ('' when it was not) and the refusal's
    counter name (`ScanOdometry.counters`)."""

    pose: Pose | None
    restarted: bool = False
    why: str = ""
    kind: str = ""


@dataclass(frozen=True)
class _Keyframe:
    pose: Pose  # the laser in odom
    surface: Matchable  # its returns as the reference (its `laser`: the scan being matched)


class ScanOdometry:
    """Base poses in odom from one laser's scans (see the module doc)."""

    def __init__(self, mount: Pose, cfg: ScanMatchConfig = ScanMatchConfig(),
                 start: Pose = IDENTITY) -> None:
        """`mount`: the laser in the base frame (`update` may change it: the laser's own
        motion is what is matched, the base follows through the current mount); `start`: the
        base pose of the first scan."""
        self.cfg, self.mount = cfg, mount
        self._start = start
        self._key: _Keyframe | None = None
        self._last: tuple[float, Pose] | None = None  # (stamp, laser pose) of the last match
        self._velocity: Pose = IDENTITY  # the last step of the laser in its own frame, per s
        self._refused_in_row = 0
        self.counters: Counter[str] = Counter()
        # converged: a step moving the points by under 0.5 mm
        self.params = IcpParams(gates_m=tuple(cfg.gates_m), tolerance=5e-4,
                                lever_m=cfg.max_range_m / 2.0)

    def update(self, scan: Scan, mount: Pose | None = None) -> ScanMatchStep:
        """The base pose at `scan.stamp` (scans of this laser, in stamp order); `mount`: the
        laser's mount now, where it changed."""
        cfg = self.cfg
        if mount is not None:
            self.mount = mount
        pts = points_in_range(scan, cfg.min_range_m, cfg.max_range_m)
        if self._key is None:
            return self._begin(scan, pts, restarted=False, why="")
        if scan.stamp <= self._last[0]:  # not a failed match: no step towards a restart
            self.counters["scan_match_out_of_order"] += 1
            return ScanMatchStep(None, False, f"scan at stamp {scan.stamp:.6f}: not after the "
                                              f"last matched scan's {self._last[0]:.6f}",
                                 "scan_match_out_of_order")
        if len(pts) < cfg.min_points:
            return self._refuse(f"{len(pts)} returns in [{cfg.min_range_m:g}, "
                                f"{cfg.max_range_m:g}] m (need {cfg.min_points})",
                                "scan_match_too_few_returns", scan, pts)
        dt = scan.stamp - self._last[0]
        v = self._velocity
        guess = compose(self._last[1], (v[0] * dt, v[1] * dt, v[2] * dt))
        key = self._key
        m = replace(key.surface, laser=pts)
        fit = icp([m], relative(key.pose, guess), self.params)
        if not fit.converged:
            return self._refuse("the match did not converge", "scan_match_not_converged",
                                scan, pts)
        _, _, _, normals, _ = matches(m, fit.pose, cfg.gates_m[-1])
        near, _ = m.tree.query(transform_points(fit.pose, pts), distance_upper_bound=cfg.inlier_m)
        frac = float(np.isfinite(near).mean())
        pose = compose(key.pose, fit.pose)
        step = relative(self._last[1], pose)
        speed, turn = math.hypot(step[0], step[1]) / dt, math.degrees(abs(step[2])) / dt
        if frac < cfg.min_inlier_fraction:
            return self._refuse(f"{100 * frac:.0f} % of the returns lie within "
                                f"{cfg.inlier_m:g} m of the reference's (need "
                                f"{100 * cfg.min_inlier_fraction:.0f} %)",
                                "scan_match_few_inliers", scan, pts)
        if constraint(normals) < cfg.min_constraint:
            return self._refuse("the surfaces fix the motion in one direction only",
                                "scan_match_degenerate", scan, pts)
        if speed > cfg.max_speed_mps or turn > cfg.max_turn_rate_dps:
            return self._refuse(f"the match implies {speed:.1f} m/s and {turn:.0f} deg/s",
                                "scan_match_implausible", scan, pts)
        self._refused_in_row = 0
        self._velocity = (step[0] / dt, step[1] / dt, step[2] / dt)
        self._last = (scan.stamp, pose)
        self.counters["scan_match_matched"] += 1
        rel = fit.pose
        if (math.hypot(rel[0], rel[1]) >= cfg.keyframe_m
                or math.degrees(abs(wrap_angle(rel[2]))) >= cfg.keyframe_deg):
            self._key = _Keyframe(pose, self._surface(scan, pts))
            self.counters["scan_match_keyframes"] += 1
        return ScanMatchStep(self._base(pose))

    # -- internals --------------------------------------------------------------------------

    def _base(self, laser_pose: Pose) -> Pose:
        x, y, phi = compose(laser_pose, relative(self.mount, IDENTITY))  # laser * mount^-1
        return (float(x), float(y), float(phi))

    def _surface(self, scan: Scan, pts) -> Matchable:
        return Matchable.build(pts, pts[:0], abs(scan.angle_increment))

    def _begin(self, scan: Scan, pts, restarted: bool, why: str) -> ScanMatchStep:
        if len(pts) < self.cfg.min_points:
            self.counters["scan_match_too_few_returns"] += 1
            return ScanMatchStep(None, False, f"scan at stamp {scan.stamp:.6f}: {len(pts)} "
                                              f"returns in range to start from (need "
                                              f"{self.cfg.min_points})",
                                 "scan_match_too_few_returns")
        laser = self._last[1] if self._last is not None else compose(self._start, self.mount)
        self._key = _Keyframe(laser, self._surface(scan, pts))
        self._last = (scan.stamp, laser)
        self._velocity = IDENTITY
        self._refused_in_row = 0
        self.counters["scan_match_keyframes"] += 1
        if restarted:
            self.counters["scan_match_restarts"] += 1
        return ScanMatchStep(self._base(laser), restarted, why,
                             "scan_match_restarts" if restarted else "")

    def _refuse(self, why: str, kind: str, scan: Scan, pts) -> ScanMatchStep:
        self.counters[kind] += 1
        self._refused_in_row += 1
        where = f"scan at stamp {scan.stamp:.6f}: {why}"
        if self._refused_in_row >= self.cfg.restart_after and len(pts) >= self.cfg.min_points:
            self._key = None
            return self._begin(scan, pts, restarted=True,
                               why=f"{where}; {self._refused_in_row} refused in a row: the "
                                   f"odometry restarts here")
        return ScanMatchStep(None, False, where, kind)
