"""Which detections stand on structure that has stayed put: walls, wall ends, door frames,
furniture.

The detector's worst real false positives sit on static structure (wall ends, door frames and
furniture legs called persons and walkers at scores of 0.6-0.99; issue 11), and on a moving
robot each becomes a confirmed ghost track. What one scan cannot tell, the laser's recent past
can: the returns such a detection stands on were there in nearly every earlier scan that could
see the spot, while a person's legs took space that was free before. (leg_tracker does the same
with a local occupancy grid, starting tracks only in free space.)

`StaticStructure` keeps, per laser, a few recent scans ("views": their returns in odom and
their ranges) and judges each new detection by its support: the current scan's returns within
`support_radius_m` of it. Over the views that could see a support return (inside the field of
view, within range, not hidden behind a nearer return), the share in which a return lay at the
same place is the detection's static share. Static: a share of at least `min_share` over at
least `min_views` views spanning `min_span_s`. A view whose beam there read no return saw
nothing either way (`no_return_sees_through: false`): dark and shiny furniture and dropouts
give none, and counted as free space they kept real furniture from ever looking static.

What it cannot tell: a person who stood still in view for `min_span_s` before the detector
found them, or a parked wheelchair seen from afar that long, looks static too. The pipeline
therefore lets a static detection update a published track near it and only keeps it from
starting one (`fusion.Pipeline`); the README gives the measured trade-off. By the same rule a
ghost confirmed before its clutter could look static (in a laser's first `min_span_s`) is fed
on by its own detections.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from drow_detect.poses import Pose, transform_points
from drow_detect.scan import Scan
from fusion.config import StaticStructureConfig

Placer = Callable[[np.ndarray], np.ndarray]
"""Laser-frame points (N, 2) of one scan to odom (the pipeline's de-skew)."""
MIN_RETURN_SHARE = 0.05
"""A scan with returns on fewer of its beams than this (a dropout, a blinded laser) is no view:
it would say every place it saw through was free."""


@dataclass(frozen=True)
class _View:
    """One earlier scan of one laser, as the static test reads it."""

    stamp: float
    pose: Pose  # the laser in odom
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    ranges: np.ndarray  # no return: +inf (nothing nearer than its range) or, as blind, -inf
    returns: cKDTree  # its returns in odom


@dataclass(frozen=True)
class StaticVerdict:
    """Per detection: whether it is static, its static share and the views that judged it."""

    static: np.ndarray  # (N,) bool
    share: np.ndarray  # (N,) share of visible (support return, view) pairs found occupied; nan: unjudged
    views: np.ndarray  # (N,) views that saw at least one of its support returns


class StaticStructure:
    """Per laser, recent views of the scene in odom and the static test of the module doc."""

    def __init__(self, config: StaticStructureConfig) -> None:
        self.config = config
        self._views: dict[str, deque[_View]] = {}

    def reset(self) -> None:
        """Forget every view (the odom frame jumped)."""
        self._views.clear()

    def add(self, topic: str, scan: Scan, pose: Pose, place: Placer | None = None,
            blind: np.ndarray | None = None) -> bool:
        """Keep `scan` as a view when `view_step_s` has passed since this laser's last one;
        views older than `window_s` go. `pose`: the laser in odom (at mid-sweep: what its
        beams are looked up with); `place`: its laser-frame points to odom (the pipeline's
        de-skew; default: all with `pose`); `blind`: beams that saw nothing the test may use
        (the robot's own body, masked), never counted as seeing through a place. A scan with
        returns on fewer than MIN_RETURN_SHARE of its beams (a dropout) is no view. Returns
        whether kept."""
        cfg = self.config
        views = self._views.setdefault(topic, deque())
        while views and views[0].stamp < scan.stamp - cfg.window_s:
            views.popleft()
        if views and scan.stamp - views[-1].stamp < cfg.view_step_s:
            return False
        valid = scan.valid
        if valid.mean() < MIN_RETURN_SHARE:
            return False
        # a no-return saw through everything, or (no_return_sees_through false) nothing: blind
        ranges = np.where(valid, scan.ranges, np.inf if cfg.no_return_sees_through else -np.inf)
        if blind is not None:
            ranges[np.asarray(blind, dtype=bool)] = -np.inf
        laser = scan.points()
        pts = place(laser) if place is not None else transform_points(pose, laser)
        views.append(_View(scan.stamp, pose, scan.angle_min, scan.angle_increment,
                           scan.range_min, scan.range_max, ranges, cKDTree(pts)))
        return True

    def judge(self, topic: str, scan: Scan, pose: Pose, laser_xy: np.ndarray,
              place: Placer | None = None) -> StaticVerdict:
        """The static verdict of detections at `laser_xy` (N, 2; laser frame) in `scan`, its
        laser at `pose` in odom (`place`: its points to odom, as in `add`), against this
        laser's views before `scan`. A detection at a non-finite position is not judged."""
        cfg = self.config
        laser_xy = np.asarray(laser_xy, dtype=float).reshape(-1, 2)
        n = len(laser_xy)
        unjudged = StaticVerdict(np.zeros(n, dtype=bool), np.full(n, np.nan),
                                 np.zeros(n, dtype=np.int64))
        views = [v for v in self._views.get(topic, ())
                 if scan.stamp - cfg.window_s <= v.stamp < scan.stamp]
        pts = scan.points()
        finite = np.isfinite(laser_xy).all(axis=1)
        if not (finite.any() and views and len(pts)):
            return unjudged
        near = [[] for _ in range(n)]  # per detection, its support returns' indices
        for i, ix in zip(np.nonzero(finite)[0],
                         cKDTree(pts).query_ball_point(laser_xy[finite], cfg.support_radius_m)):
            near[i] = ix
        owner = np.concatenate([np.full(len(ix), i) for i, ix in enumerate(near)]).astype(np.int64)
        if not len(owner):
            return unjudged
        mine_xy = pts[np.concatenate(near).astype(np.int64)]
        support = place(mine_xy) if place is not None else transform_points(pose, mine_xy)
        visible, occupied = self._look(views, support)  # (V, K) each
        mine = np.zeros((len(owner), n))
        mine[np.arange(len(owner)), owner] = 1.0  # support return -> its detection
        looks = visible.astype(float) @ mine  # (V, N): support returns each view saw
        hits = (visible & occupied).astype(float) @ mine
        seen = looks > 0
        n_views = seen.sum(axis=0)
        stamps = np.array([v.stamp for v in views])[:, None]
        span = (np.where(seen, stamps, -np.inf).max(axis=0)
                - np.where(seen, stamps, np.inf).min(axis=0))
        total = looks.sum(axis=0)
        share = np.full(n, np.nan)
        np.divide(hits.sum(axis=0), total, out=share, where=total > 0)
        static = ((n_views >= cfg.min_views) & (span >= cfg.min_span_s)
                  & (np.nan_to_num(share) >= cfg.min_share))
        return StaticVerdict(static, share, n_views)

    def _look(self, views: list[_View], xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per view and odom point (V, K): whether the view could see the point (in its field of
        view and range, its beam not ending more than `occlusion_margin_m` before it), and
        whether it had a return there (within `match_m` plus its beam spacing at that range)."""
        cfg = self.config
        pose = np.array([v.pose for v in views])
        c, s = np.cos(pose[:, 2:3]), np.sin(pose[:, 2:3])
        dx, dy = xy[None, :, 0] - pose[:, 0:1], xy[None, :, 1] - pose[:, 1:2]
        lx, ly = c * dx + s * dy, c * dy - s * dx  # the points in each view's laser frame
        r = np.hypot(lx, ly)
        a0 = np.array([v.angle_min for v in views])[:, None]
        inc = np.array([v.angle_increment for v in views])[:, None]
        beams = np.array([len(v.ranges) for v in views])[:, None]
        period = 2.0 * np.pi / np.abs(inc)  # as Scan.beam_index: any 2 pi range, either sign
        idx = np.rint(np.mod((np.arctan2(ly, lx) - a0) / inc + 0.5, period) - 0.5).astype(np.int64)
        inside = ((idx >= 0) & (idx < beams)
                  & (r >= np.array([v.range_min for v in views])[:, None])
                  & (r <= np.array([v.range_max for v in views])[:, None]))
        visible = np.zeros_like(inside)
        occupied = np.zeros_like(inside)
        tol = cfg.match_m + r * np.abs(inc)  # the beams' spacing at that range too
        for k, v in enumerate(views):
            cols = np.nonzero(inside[k])[0]
            cols = cols[v.ranges[idx[k, cols]] >= r[k, cols] - cfg.occlusion_margin_m]
            if not len(cols):
                continue
            visible[k, cols] = True
            dist, _ = v.returns.query(xy[cols], distance_upper_bound=float(tol[k, cols].max()))
            occupied[k, cols] = dist <= tol[k, cols]
        return visible, occupied
