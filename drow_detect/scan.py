"""The `Scan` value: one 2D laser scan in its own frame, any geometry (REP-103 conventions).

Beam i is at ``angle_min + i * angle_increment``; the increment may be negative. A reading of 0,
NaN, +-inf or outside ``[range_min, range_max]`` is "no return" and is flagged by `valid`, never
raised on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

# The public DROW release: SICK S300, 450 beams, linspace(-112.25 deg, +112.25 deg, 450).
DROW_N_BEAMS = 450
DROW_ANGLE_MIN = math.radians(-112.25)
DROW_ANGLE_INCREMENT = math.radians(224.5) / (DROW_N_BEAMS - 1)
DROW_NO_RETURN = 29.96
"""The value the DROW csv files store for "no return"."""
DROW_RANGE_MAX = 29.95
"""Largest real reading in DROW files; `DROW_NO_RETURN` lies above it and so reads as invalid."""
DROW_RANGE_MIN = 0.01
ANGLE_MAX_TOLERANCE_BEAMS = 1.5
"""`Scan.from_ros` refuses a LaserScan whose `angle_max` is further than this many increments
from its last beam's angle (``angle_min + (n - 1) * angle_increment``): the ranges and the
angles disagree. Drivers off by one beam (real logs: CARMEN's ROBOTLASER1) still pass."""


@dataclass(frozen=True, eq=False)
class Scan:
    """One laser scan: ranges (m) with their geometry, stamp (s, float64) and frame id."""

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float = 0.0
    range_max: float = math.inf
    stamp: float = 0.0
    frame_id: str = "laser"
    seq: int | None = None
    time_increment: float = 0.0
    """Seconds between consecutive beams (LaserScan.time_increment; the stamp is beam 0's):
    a moving robot's scan is de-skewed with it. 0: unknown or instantaneous."""
    _angles: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ranges = np.asarray(self.ranges, dtype=np.float64)
        if ranges.ndim != 1 or ranges.size == 0:
            raise ValueError(f"Scan.ranges must be a non-empty 1-D array, got shape {ranges.shape}")
        ranges = ranges.copy()
        ranges.flags.writeable = False
        object.__setattr__(self, "ranges", ranges)
        for name in ("angle_min", "angle_increment", "range_min", "stamp", "time_increment"):
            value = float(getattr(self, name))
            if not math.isfinite(value):
                raise ValueError(f"Scan.{name} must be finite, got {value}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "range_max", float(self.range_max))
        if self.angle_increment == 0.0:
            raise ValueError("Scan.angle_increment must be non-zero")
        if abs(self.angle_increment) * (ranges.size - 1) > 2 * math.pi + 1e-6:
            raise ValueError(
                f"Scan covers more than 360 deg: {ranges.size} beams at "
                f"{math.degrees(self.angle_increment):.4f} deg"
            )
        if not self.range_min >= 0.0 or not self.range_max > self.range_min:
            raise ValueError(
                f"Scan needs 0 <= range_min < range_max, got [{self.range_min}, {self.range_max}]"
            )

    # -- construction -------------------------------------------------------------------

    @classmethod
    def from_ros(cls, msg: Any, seq: int | None = None) -> "Scan":
        """Build from a `sensor_msgs/LaserScan` (rclpy message or decoded MCAP object)."""
        stamp = msg.header.stamp
        sec = getattr(stamp, "sec", None)
        nanosec = getattr(stamp, "nanosec", None)
        if sec is None or nanosec is None:
            raise ValueError("LaserScan.header.stamp must have 'sec' and 'nanosec'")
        try:
            scan = cls(
                ranges=np.asarray(msg.ranges, dtype=np.float64),
                angle_min=float(msg.angle_min),
                angle_increment=float(msg.angle_increment),
                range_min=float(msg.range_min),
                range_max=float(msg.range_max),
                stamp=float(sec) + 1e-9 * float(nanosec),
                frame_id=str(msg.header.frame_id),
                seq=seq,
                time_increment=float(getattr(msg, "time_increment", 0.0)),
            )
            angle_max = getattr(msg, "angle_max", None)  # a duck-typed message may lack it
            if angle_max is not None:
                scan._check_angle_max(float(angle_max))
            return scan
        except ValueError as exc:
            raise ValueError(f"LaserScan in frame '{msg.header.frame_id}': {exc}") from None

    @classmethod
    def drow(cls, ranges: np.ndarray, stamp: float = 0.0, seq: int | None = None,
             frame_id: str = "laser") -> "Scan":
        """A scan in the public DROW geometry (450 beams, -112.25..+112.25 deg)."""
        ranges = np.asarray(ranges, dtype=np.float64)
        if ranges.shape != (DROW_N_BEAMS,):
            raise ValueError(f"a DROW scan has {DROW_N_BEAMS} beams, got {ranges.shape}")
        return cls(ranges, DROW_ANGLE_MIN, DROW_ANGLE_INCREMENT, DROW_RANGE_MIN, DROW_RANGE_MAX,
                   stamp, frame_id, seq)

    def replace(self, **changes: Any) -> "Scan":
        """A copy with some fields changed (e.g. new ranges with the same geometry)."""
        kwargs = {k: getattr(self, k) for k in (
            "ranges", "angle_min", "angle_increment", "range_min", "range_max", "stamp",
            "frame_id", "seq", "time_increment")}
        kwargs.update(changes)
        return Scan(**kwargs)

    def decimated(self, k: int, phase: int = 0) -> "Scan":
        """This scan as a laser with k times its angular increment sees it: every k-th beam
        from `phase` (a 0.35 deg scan at k = 3 is a 1.05 deg scan; an object keeps 1/k of its
        returns, as one k times as far would). The stamp moves to the new beam 0's time
        (original beam `phase`), as `time_increment` counts from it."""
        if k < 1 or not 0 <= phase < k or phase >= self.n_beams:
            raise ValueError(f"decimation by {k} at phase {phase} of {self.n_beams} beams: "
                             f"need k >= 1 and 0 <= phase < min(k, beams)")
        return self.replace(ranges=self.ranges[phase::k],
                            stamp=self.stamp + phase * self.time_increment,
                            angle_min=self.angle_min + phase * self.angle_increment,
                            angle_increment=k * self.angle_increment,
                            time_increment=k * self.time_increment)

    # -- derived values -----------------------------------------------------------------

    @property
    def n_beams(self) -> int:
        return int(self.ranges.size)

    @property
    def angle_max(self) -> float:
        """Angle of the last beam (REP: ``angle_min + (n - 1) * angle_increment``)."""
        return self.angle_min + (self.n_beams - 1) * self.angle_increment

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in radians, ``angle_min + i * angle_increment`` (read-only, cached)."""
        if self._angles is None:
            angles = self.angle_min + np.arange(self.n_beams) * self.angle_increment
            angles.flags.writeable = False
            object.__setattr__(self, "_angles", angles)
        return self._angles  # type: ignore[return-value]

    @property
    def valid(self) -> np.ndarray:
        """True where the beam has a return: finite, non-zero and inside [range_min, range_max]."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r > 0.0) & (r >= self.range_min) & (r <= self.range_max)

    def filled(self, no_return: float) -> np.ndarray:
        """Ranges with every "no return" replaced by `no_return` (e.g. DROW's padding depth)."""
        return np.where(self.valid, self.ranges, no_return)

    def points(self, only_valid: bool = True) -> np.ndarray:
        """Cartesian points (N, 2) in the scan frame; invalid beams dropped (or NaN)."""
        r = np.where(self.valid, self.ranges, np.nan)
        xy = np.stack([r * np.cos(self.angles), r * np.sin(self.angles)], axis=1)
        return xy[self.valid] if only_valid else xy

    def beam_index(self, angle: float | np.ndarray) -> np.ndarray:
        """Fractional beam index of an angle, wrapped to [-0.5, 2pi/|increment| - 0.5).

        Works for negative increments and for angles given in any 2pi range.
        """
        period = 2.0 * math.pi / abs(self.angle_increment)
        raw = (np.asarray(angle, dtype=np.float64) - self.angle_min) / self.angle_increment
        return np.mod(raw + 0.5, period) - 0.5

    def in_view(self, angle: float | np.ndarray) -> np.ndarray:
        """Whether an angle lies inside the scanned field of view."""
        idx = self.beam_index(angle)
        return (idx >= -0.5) & (idx <= self.n_beams - 0.5)

    def _check_angle_max(self, angle_max: float) -> None:
        """Refuse a message's `angle_max` that disagrees with this scan's beams (beams missing
        or added, or a wrong angle field), naming both: reading the angles from `angle_min` and
        the increment alone would put every beam of such a scan somewhere, silently."""
        if not math.isfinite(angle_max):
            raise ValueError(f"angle_max must be finite, got {angle_max}")
        last = self.angle_max
        off = (angle_max - last) / abs(self.angle_increment)
        if abs(off) > ANGLE_MAX_TOLERANCE_BEAMS:
            implied = (angle_max - self.angle_min) / self.angle_increment + 1
            raise ValueError(
                f"angle_max {math.degrees(angle_max):.3f} deg is {off:+.1f} increments from the "
                f"last beam's {math.degrees(last):.3f} deg: angle_min "
                f"{math.degrees(self.angle_min):.3f} deg to angle_max at angle_increment "
                f"{math.degrees(self.angle_increment):.4f} deg is {implied:.1f} beams, but "
                f"ranges has {self.n_beams} (beams missing, or a wrong angle field)")

    def same_geometry(self, other: "Scan") -> bool:
        return (self.n_beams == other.n_beams
                and math.isclose(self.angle_min, other.angle_min, abs_tol=1e-9)
                and math.isclose(self.angle_increment, other.angle_increment, abs_tol=1e-12))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scan):
            return NotImplemented
        return (self.same_geometry(other) and self.stamp == other.stamp
                and self.frame_id == other.frame_id and self.range_min == other.range_min
                and self.range_max == other.range_max and self.seq == other.seq
                and self.time_increment == other.time_increment
                and np.array_equal(self.ranges, other.ranges, equal_nan=True))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (f"Scan(n_beams={self.n_beams}, angle_min={math.degrees(self.angle_min):.2f} deg, "
                f"angle_increment={math.degrees(self.angle_increment):.4f} deg, "
                f"stamp={self.stamp:.6f}, frame_id='{self.frame_id}', seq={self.seq})")
