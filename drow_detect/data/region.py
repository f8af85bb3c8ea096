"""Evaluation regions: the polygon (laser frame) inside which a recording's labels are complete.

Real recordings labelled in a sector or a hand-drawn polygon carry it as `/ground_truth/region`
(`geometry_msgs/PolygonStamped`, laser frame, once). Outside it nothing is labelled, so a fair
score drops detections and labels there, and training treats only what is provably background
(static structure) as background there (`drow_detect.real_windows`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.path import Path as MplPath

REGION_TOPIC = "/ground_truth/region"
POLYGON_STAMPED = "geometry_msgs/msg/PolygonStamped"


@dataclass(frozen=True, eq=False)
class Region:
    """A simple polygon in a laser frame; `contains` says which points lie inside (or on it)."""

    polygon: np.ndarray  # (K, 2) vertices, metres, in order
    frame_id: str = "laser"

    def __post_init__(self) -> None:
        poly = np.asarray(self.polygon, dtype=np.float64)
        if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
            raise ValueError(f"a region needs at least 3 (x, y) vertices, got shape {poly.shape}")
        if not np.isfinite(poly).all():
            raise ValueError("a region's vertices must be finite")
        object.__setattr__(self, "polygon", poly)
        object.__setattr__(self, "_path", MplPath(poly, closed=False))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        """(n,) bool: which of the points xy (n, 2) lie inside the polygon (1 mm tolerance)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if len(xy) == 0:
            return np.zeros(0, dtype=bool)
        path: MplPath = self._path  # type: ignore[attr-defined]
        # the sign of `radius` that grows the polygon depends on its orientation
        grow = 1e-3 if _signed_area(self.polygon) > 0 else -1e-3
        return path.contains_points(xy, radius=grow) | path.contains_points(xy, radius=-grow)

    def to_message(self, stamp: dict) -> dict:
        """A `geometry_msgs/PolygonStamped` as a plain dict (for `McapLogWriter.write`)."""
        return {"header": {"stamp": stamp, "frame_id": self.frame_id},
                "polygon": {"points": [{"x": float(x), "y": float(y), "z": 0.0}
                                       for x, y in self.polygon]}}

    @classmethod
    def from_message(cls, msg: Any) -> "Region":
        """From a decoded `geometry_msgs/PolygonStamped`."""
        pts = [(p.x, p.y) for p in msg.polygon.points]
        return cls(np.array(pts, dtype=np.float64).reshape(-1, 2), msg.header.frame_id)


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
