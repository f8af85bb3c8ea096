"""The robot's own body in its lasers' scans: masking it, and finding it in a log.

A laser mounted on a robot sees parts of the robot (a pillar, a bumper corner, a cable, another
laser's housing) at the ends of its fan. Those returns never move, whatever the robot does, and
a detector trained on people calls a 5 cm post 0.3 m from the laser a leg: in the real
`leigh_empty_room.mcap` they were a third of the rear laser's false persons. `SelfMask` reads
them as no return (a laser's `mask_deg` beam intervals and the robot's `footprint` polygon of
the pipeline config), the same way for `fusion.Pipeline` and `drow-eval negatives`.

`find_self_mask` proposes `mask_deg` from a recording: beams whose return is near (within
`max_range_m`) and steady (range spread below `max_spread_m`) in nearly every scan. On a moving
robot only its body stays put like that; on a robot that stands next to a wall for the whole log
the wall would qualify too, so check the proposal against the robot (`drow-self-mask` prints it
as YAML comments with the evidence).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np
from matplotlib.path import Path as MplPath

from drow_detect.poses import Pose, transform_points
from drow_detect.scan import Scan
from fusion.config import FusionConfig

Interval = tuple[float, float]


def beams_in_intervals(angles_rad: np.ndarray, intervals: Sequence[Interval]) -> np.ndarray:
    """Which beams lie in any [from, to] interval (degrees, any convention: measured from
    `from`, modulo 360, so [170, 190] and [-190, -170] are the same beams)."""
    deg = np.degrees(np.asarray(angles_rad, dtype=np.float64))
    inside = np.zeros(deg.shape, dtype=bool)
    for lo, hi in intervals:
        inside |= np.mod(deg - lo, 360.0) <= hi - lo
    return inside


class SelfMask:
    """The returns of the robot's own body, per laser topic: `mask_deg` beams and the returns
    that fall inside the robot's `footprint` (base frame; needs the laser's mount)."""

    def __init__(self, mask_deg: Mapping[str, Sequence[Interval]],
                 footprint: Sequence[tuple[float, float]] = ()) -> None:
        self.mask_deg = {t: tuple(v) for t, v in mask_deg.items() if v}
        self.footprint = MplPath(np.asarray(footprint, dtype=np.float64)) if footprint else None

    @classmethod
    def from_config(cls, config: FusionConfig) -> "SelfMask":
        """The masks of a pipeline config: its lasers' `mask_deg` and its `footprint`."""
        return cls({laser.topic: laser.mask_deg for laser in config.lasers}, config.footprint)

    def __bool__(self) -> bool:
        return bool(self.mask_deg) or self.footprint is not None

    def dropped(self, topic: str, scan: Scan, mount: Pose | None) -> np.ndarray:
        """Valid returns of `scan` (from `topic`) that are the robot itself (bool per beam)."""
        drop = beams_in_intervals(scan.angles, self.mask_deg.get(topic, ()))
        if self.footprint is not None:
            if mount is None:
                raise ValueError(f"{topic}: a footprint needs the laser's mount")
            base = transform_points(mount, scan.points(only_valid=False))
            drop |= self.footprint.contains_points(np.nan_to_num(base, nan=1e9))
        return drop & scan.valid

    def apply(self, topic: str, scan: Scan, mount: Pose | None = None) -> tuple[Scan, int]:
        """(`scan` with its body returns read as no return (NaN), how many there were)."""
        if not self:
            return scan, 0
        drop = self.dropped(topic, scan, mount)
        n = int(drop.sum())
        return (scan.replace(ranges=np.where(drop, np.nan, scan.ranges)) if n else scan), n


def find_self_mask(scans: Iterable[Scan], max_range_m: float = 0.6, min_share: float = 0.95,
                   max_spread_m: float = 0.03, margin_beams: int = 1, where: str = "scans"
                   ) -> tuple[list[Interval], dict[str, float]]:
    """(`mask_deg` intervals, evidence) of the beams that see the robot itself in `scans` (one
    laser, one beam geometry): a return within `max_range_m` in at least `min_share` of the scans,
    with a spread (inter-quartile range) of at most `max_spread_m`. Each run of such beams is
    widened by `margin_beams` on both sides (the edge beams of a body part go near and far as
    the part's edge mixes with what is behind it). Evidence: scans, beams masked, share of the
    scans' valid returns they held. `where` names the scans in errors (log and topic)."""
    ranges: list[np.ndarray] = []
    first: Scan | None = None
    for scan in scans:
        if first is None:
            first = scan
        elif (scan.n_beams, scan.angle_min, scan.angle_increment) != (
                first.n_beams, first.angle_min, first.angle_increment):
            raise ValueError(f"{where}: the scan at stamp {scan.stamp:.6f} has {scan.n_beams} "
                             f"beams from {scan.angle_min:.6f} rad by {scan.angle_increment:.6f}, "
                             f"the first {first.n_beams} from {first.angle_min:.6f} by "
                             f"{first.angle_increment:.6f}: one laser's scans, one geometry")
        ranges.append(np.where(scan.valid, scan.ranges, np.nan))
    if first is None:
        raise ValueError(f"{where}: no scans")
    r = np.vstack(ranges)
    near = np.isfinite(r) & (r <= max_range_m)
    body = near.mean(axis=0) >= min_share
    for i in np.flatnonzero(body):  # few beams: the steady ones among the nearly always near
        q1, q3 = np.quantile(r[near[:, i], i], [0.25, 0.75])
        body[i] = q3 - q1 <= max_spread_m
    body = _widened(body, margin_beams)
    angles = first.angles
    step = abs(math.degrees(first.angle_increment))
    intervals: list[Interval] = []
    for lo_i, hi_i in _runs(body):
        a = np.degrees(angles[[lo_i, hi_i]])
        lo, hi = float(a.min()) - step / 2, float(a.max()) + step / 2
        intervals.append((round(lo, 3), round(hi, 3)))
    valid = np.isfinite(r)
    evidence = {"scans": float(len(r)), "beams": float(body.sum()),
                "share_of_returns": float(valid[:, body].sum() / max(valid.sum(), 1))}
    return intervals, evidence


def _widened(mask: np.ndarray, k: int) -> np.ndarray:
    out = mask.copy()
    for s in range(1, k + 1):
        out[s:] |= mask[:-s]
        out[:-s] |= mask[s:]
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True."""
    d = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1))
