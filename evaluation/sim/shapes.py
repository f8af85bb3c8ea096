"""Collections of the two primitive kinds the ray caster knows: circles and segments.

A shape is built in its own frame (x forward/along, y left) and placed with a pose; each
primitive carries a material index into `config.MATERIAL_NAMES`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from evaluation.sim.config import MATERIAL_NAMES

MAT: dict[str, int] = {name: i for i, name in enumerate(MATERIAL_NAMES)}


@dataclass
class Shapes:
    """Circles (x, y, r, material) and segments (x0, y0, x1, y1, material), as lists."""

    circles: list[tuple[float, float, float, int]] = field(default_factory=list)
    segments: list[tuple[float, float, float, float, int]] = field(default_factory=list)

    def circle(self, x: float, y: float, r: float, mat: str = "matte") -> "Shapes":
        self.circles.append((x, y, r, MAT[mat]))
        return self

    def segment(self, x0: float, y0: float, x1: float, y1: float, mat: str = "matte") -> "Shapes":
        self.segments.append((x0, y0, x1, y1, MAT[mat]))
        return self

    def box(self, cx: float, cy: float, w: float, l: float, mat: str = "matte") -> "Shapes":
        """An axis-aligned closed box of size w (x) by l (y) centred at (cx, cy)."""
        x0, x1, y0, y1 = cx - w / 2, cx + w / 2, cy - l / 2, cy + l / 2
        for a, b, c, d in ((x0, y0, x1, y0), (x1, y0, x1, y1), (x1, y1, x0, y1), (x0, y1, x0, y0)):
            self.segment(a, b, c, d, mat)
        return self

    def legs(self, cx: float, cy: float, w: float, l: float, r: float, mat: str = "matte",
             inset: float = 0.03) -> "Shapes":
        """Four legs (circles of radius r) at the corners of a w x l footprint."""
        hx, hy = w / 2 - inset - r, l / 2 - inset - r
        for sx in (-1, 1):
            for sy in (-1, 1):
                self.circle(cx + sx * hx, cy + sy * hy, r, mat)
        return self

    def extend(self, other: "Shapes") -> "Shapes":
        self.circles.extend(other.circles)
        self.segments.extend(other.segments)
        return self

    def placed(self, x: float, y: float, yaw: float) -> "Shapes":
        """A copy moved from the shape frame to the pose (x, y, yaw)."""
        c, s = math.cos(yaw), math.sin(yaw)
        out = Shapes()
        out.circles = [(x + c * a - s * b, y + s * a + c * b, r, m) for a, b, r, m in self.circles]
        out.segments = [(x + c * a - s * b, y + s * a + c * b, x + c * p - s * q, y + s * p + c * q, m)
                        for a, b, p, q, m in self.segments]
        return out

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(circles (k, 3), circle materials (k,), segments (m, 4), segment materials (m,))."""
        c = np.array(self.circles, dtype=np.float64).reshape(-1, 4)
        s = np.array(self.segments, dtype=np.float64).reshape(-1, 5)
        return (c[:, :3].copy(), c[:, 3].astype(np.intp), s[:, :4].copy(),
                s[:, 4].astype(np.intp))
