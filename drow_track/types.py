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
    stamps lost (at the nominal `scan_period_s`) count as misses, and `age` counts them all.
    """

    id: int
    status: TrackStatus
    state: np.ndarray
    covariance: np.ndarray
    class_probs: dict[str, float]
    confidence: float
    age: int
    hits: int
    misses: int
    last_seen: float = math.nan
    """Stamp (s) of the track's last detection (NaN where unknown)."""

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
