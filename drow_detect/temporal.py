"""Past scans as extra input channels: re-projection into the current laser frame, and history.

A temporal DROW model (`temporal.scans` > 1) sees, for every beam of the current scan, the window
of the current scan and the same window (same angles, same centre depth) cut from earlier scans.
Those earlier scans are first moved into the current laser frame with odometry: every return of
a past scan becomes a point in the odometry frame (through that scan's laser pose) and then in the
current laser frame, and is binned to the nearest current beam, the nearest return winning (a
z-buffer). Beams no past return falls on read "no return". The public DROW code shifted past
scans by the odometry rotation only; the full re-projection also accounts for translation, which
matters for a robot moving at walking speed past objects a metre away.

Poses are planar laser poses ``(x, y, phi)`` in one fixed frame (odometry's), metres and radians;
their algebra (`compose`, `relative`, `check_pose`) lives in `drow_detect.poses`.
`ScanHistory` keeps the past scans of one laser stream and breaks the history, rather than align
across it, when the stream has a gap, runs backwards, or the odometry jumps (moves or turns
too far between two scans); each restart is logged.

A past return lands on one beam only, so where the robot has come closer to a surface, beams
between its re-projected returns read "no return"; one-beam holes between returns of about the
same depth are filled with their mean (on the simulator's training split they were about four
in five of the extra no-returns of a scan four back). Wider holes stay.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drow_detect.config import TemporalConfig
from drow_detect.poses import Pose, check_pose, compose, relative, transform_points, wrap_angle
from drow_detect.scan import Scan

log = logging.getLogger(__name__)

LOGGED_BREAKS = 3
"""History restarts of one stream logged as warnings; later ones go to the debug level."""


def project_points(points: np.ndarray, past_pose: Pose, now_pose: Pose, now: Scan) -> np.ndarray:
    """Ranges (N,) of `now`'s beams from points (K, 2) of a scan taken at `past_pose`.

    Each point goes to the nearest beam of `now` (outside its field of view: dropped); the
    nearest point of a beam wins; beams without a point are NaN (no return), except one-beam
    holes on a surface (`fill_single_holes`). Points outside `now`'s [range_min, range_max] are
    dropped.
    """
    out = np.full(now.n_beams, np.inf)
    if len(points):
        moved = transform_points(relative(now_pose, past_pose), points)
        x, y = moved[:, 0], moved[:, 1]
        rho = np.hypot(x, y)
        idx = np.rint(now.beam_index(np.arctan2(y, x))).astype(np.intp)
        ok = (idx >= 0) & (idx < now.n_beams) & (rho >= now.range_min) & (rho <= now.range_max)
        ok &= rho > 0.0
        np.minimum.at(out, idx[ok], rho[ok])
    out[np.isinf(out)] = np.nan
    return fill_single_holes(out)


HOLE_TOLERANCE_M = 0.1
HOLE_TOLERANCE_REL = 0.02
"""A one-beam hole is filled when its neighbours differ by at most 0.1 m + 2 % of their depth."""


def fill_single_holes(ranges: np.ndarray) -> np.ndarray:
    """`ranges` with each one-beam no-return (NaN) between two returns of about the same depth
    set to their mean: the beam a surface the robot came closer to spreads over (a re-projected
    return lands on one beam only). Holes at depth edges and wider gaps stay."""
    r = ranges
    if r.size < 3:
        return r
    mid, left, right = r[1:-1], r[:-2], r[2:]
    with np.errstate(invalid="ignore"):
        mean = 0.5 * (left + right)
        fill = (np.isnan(mid) & (np.abs(left - right)
                                 <= HOLE_TOLERANCE_M + HOLE_TOLERANCE_REL * mean))
    out = r.copy()
    out[1:-1][fill] = mean[fill]
    return out


def align_scan(past: Scan, past_pose: Pose, now: Scan, now_pose: Pose) -> np.ndarray:
    """Ranges (N,) of `past` re-projected onto the beams of `now` (NaN: no return)."""
    return project_points(past.points(), past_pose, now_pose, now)


@dataclass(frozen=True)
class _Past:
    stamp: float
    pose: Pose
    points: np.ndarray  # (K, 2) returns in that scan's own laser frame


class ScanHistory:
    """The recent scans of one laser stream and their poses, for temporal inputs.

    `step(scan, pose)` returns the scan's input ranges (T, N), the current scan first, then the
    scans `stride`, 2 `stride`, ... back, re-projected into the current frame; it then remembers
    the scan. Where the history is shorter than needed (the start of a stream, or after a break)
    the oldest scan it has is repeated, the current one when it has none, as if the world had
    stood still. `breaks` counts the breaks (gaps, stamps that do not increase, odometry jumps).
    """

    def __init__(self, cfg: TemporalConfig) -> None:
        self.cfg = cfg
        self._past: deque[_Past] = deque(maxlen=max((cfg.scans - 1) * cfg.stride, 1))
        self.breaks = 0
        self.last_break: str | None = None

    def __len__(self) -> int:
        return len(self._past)

    def clear(self) -> None:
        self._past.clear()

    def _check_continuity(self, scan: Scan, pose: Pose) -> None:
        if not self._past:
            return
        last = self._past[-1]
        reason = None
        if not scan.stamp > last.stamp:
            reason = f"stamp {scan.stamp:.6f} does not increase (previous {last.stamp:.6f})"
        elif scan.stamp - last.stamp > self.cfg.max_gap_s:
            reason = (f"a gap of {scan.stamp - last.stamp:.3f} s before stamp {scan.stamp:.6f} "
                      f"(max_gap_s {self.cfg.max_gap_s:g})")
        else:
            moved = math.hypot(pose[0] - last.pose[0], pose[1] - last.pose[1])
            turned = abs(math.degrees(wrap_angle(pose[2] - last.pose[2])))
            if moved > self.cfg.max_jump_m:
                reason = (f"odometry jumps {moved:.2f} m between stamps {last.stamp:.6f} and "
                          f"{scan.stamp:.6f} (max_jump_m {self.cfg.max_jump_m:g})")
            elif turned > self.cfg.max_turn_deg:
                reason = (f"odometry turns {turned:.1f} deg between stamps {last.stamp:.6f} and "
                          f"{scan.stamp:.6f} (max_turn_deg {self.cfg.max_turn_deg:g})")
        if reason is not None:
            self.breaks += 1
            self.last_break = reason
            self._past.clear()
            if self.breaks <= LOGGED_BREAKS:
                log.warning("temporal input history restarts: %s%s", reason,
                            " (further restarts of this stream are logged at debug level)"
                            if self.breaks == LOGGED_BREAKS else "")
            else:
                log.debug("temporal input history restarts: %s", reason)

    def channels(self, scan: Scan, pose: Pose, padding_depth: float) -> np.ndarray:
        """Input ranges (T, N) of `scan` at laser pose `pose` (no-returns filled with padding),
        from the history as it is (nothing is remembered; `step` does both)."""
        cfg = self.cfg
        out = np.empty((cfg.scans, scan.n_beams))
        out[0] = scan.filled(padding_depth)
        for k in range(1, cfg.scans):
            back = min(k * cfg.stride, len(self._past))
            if back == 0:
                out[k] = out[0]
                continue
            past = self._past[-back]
            aligned = project_points(past.points, past.pose, pose, scan)
            out[k] = np.where(np.isnan(aligned), padding_depth, aligned)
        return out

    def step(self, scan: Scan, pose: Sequence[float], padding_depth: float,
             inputs: bool = True, base: bool = False) -> np.ndarray | None:
        """Input ranges (T, N) of `scan` (see the class doc; None unless `inputs`: the scan is
        only remembered); then `scan` joins the history. `pose` is the laser's, or with `base`
        the robot base's (odometry), which `laser_mount` turns into the laser's."""
        p = check_pose(pose, f"{'base' if base else 'laser'} pose of the scan at stamp "
                             f"{scan.stamp:.6f}")
        if base:
            p = compose(p, self.cfg.laser_mount)
        self._check_continuity(scan, p)
        out = self.channels(scan, p, padding_depth) if inputs else None
        if self.cfg.scans > 1:
            self._past.append(_Past(scan.stamp, p, scan.points()))
        return out
