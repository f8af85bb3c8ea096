"""Value types at the tracker's boundary: a detection in, a track out."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np


class TrackStatus(str, Enum):
    """Lifecycle state of a track."""

    TENTATIVE = "tentative"
    CONFIRMED = "confirmed"
    COASTING = "coasting"
    DELETED = "deleted"


@dataclass(frozen=True)
class Detection:
    """One detection in the fixed (odom) frame: position, detector score, class probabilities."""

    x: float
    y: float
    score: float = 1.0
    probs: dict[str, float] = field(default_factory=dict)
    cls: str | None = None

    def __post_init__(self) -> None:
        if not (math.isfinite(self.x) and math.isfinite(self.y)):
            raise ValueError(f"detection position must be finite, got ({self.x}, {self.y})")
        if not (0.0 <= self.score <= 1.0):
            raise ValueError(f"detection score must be in [0, 1], got {self.score}")
        for name, p in self.probs.items():
            if not (0.0 <= p <= 1.0):
                raise ValueError(f"detection probs['{name}'] must be in [0, 1], got {p}")


@dataclass(frozen=True)
class Track:
    """A reported track: stable id, state [x, y, vx, vy], 4x4 covariance, class belief.

    `id`: a confirmed (or coasting) track's id is 1, 2, 3, ... in the order tracks are first
    reported confirmed, and stays the track's for its life; trial tracks started from clutter
    never use one. A tentative track (only with `include_tentative`) has a negative id of its
    own numbering, -(internal hypothesis id): unique among the tentative tracks of a run, never
    equal to a confirmed id, and replaced by the next public id when the track is confirmed.
    `hits` and `misses` count scans with and without the track's detection; scans a gap between
    stamps lost (at the fastest laser's measured period, `Tracker.gap_period`) count as
    misses, and `age` counts them all.
    """

    id: int
    status: TrackStatus
    state: np.ndarray
    covariance: np.ndarray
    class_probs: dict[str, float]
    confidence: float
    """Probability that the track is a real object now, as `confidence.calibration` maps its
    existence evidence (its LLR capped at `lifecycle.score_cap` plus its detections' score
    log-odds, decayed over time by `lifecycle.score_evidence_survival_per_s`, IPDA's survival
    probability per second), whether it took a detection within the last scan period, and that
    detection's score
    (`drow_track.config.ConfidenceConfig`). Without coefficients: sigmoid of the evidence,
    which ranks tracks but is not calibrated."""
    age: int
    hits: int
    misses: int
    last_seen: float = math.nan
    """Stamp (s) of the track's last detection (NaN where unknown)."""
    last_score: float = math.nan
    """Detector score of the track's last detection (NaN where unknown)."""

    @property
    def position(self) -> np.ndarray:
        """[x, y] in metres."""
        return self.state[:2]

    @property
    def velocity(self) -> np.ndarray:
        """[vx, vy] in metres per second."""
        return self.state[2:]

    @property
    def class_name(self) -> str:
        """The most probable class."""
        return max(self.class_probs, key=self.class_probs.__getitem__)


@dataclass(frozen=True)
class FieldOfView:
    """Where one laser scan could see an object, in the fixed frame: the laser at (x, y)
    looking along `heading`, beams from `angle_min` to `angle_max` (rad, relative to the
    heading; either order, as a negative increment gives them), returns out to `range_max`.
    A track outside it is not "missed" by that scan (P_D = 0: no evidence either way).
    `margin_m` widens it, so a track at the edge can still take its detection."""

    x: float
    y: float
    heading: float
    angle_min: float
    angle_max: float
    range_max: float = math.inf
    range_min: float = 0.0
    margin_m: float = 0.3

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(n,) bool: which positions (n, 2) lie inside the (widened) field of view."""
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        dx, dy = xy[:, 0] - self.x, xy[:, 1] - self.y
        r = np.hypot(dx, dy)
        inside = (r >= self.range_min - self.margin_m) & (r <= self.range_max + self.margin_m)
        lo, hi = sorted((self.angle_min, self.angle_max))
        if hi - lo >= 2 * math.pi - 1e-9:
            return inside
        a = np.arctan2(dy, dx) - self.heading
        mid = 0.5 * (lo + hi)
        off = np.abs((a - mid + math.pi) % (2 * math.pi) - math.pi)  # from the fan's centre
        slack = np.arcsin(np.minimum(1.0, self.margin_m / np.maximum(r, 1e-9)))
        return inside & ((off <= 0.5 * (hi - lo) + slack) | (r <= self.margin_m))
