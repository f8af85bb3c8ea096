"""Floor plans of care-facility areas: corridors with resident rooms, halls, and wings (both).

A layout is a set of axis-aligned rectangular spaces, the walls between them (segments, with
gaps for doorways), the doorways themselves and open door leaves. Furniture comes later
(`furniture.py`); this module only decides where the walls are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from evaluation.sim.config import WorldConfig
from evaluation.sim.shapes import Shapes

KINDS: tuple[str, ...] = ("corridor", "hall", "wing")


@dataclass(frozen=True)
class Space:
    """An axis-aligned free rectangle: a corridor, a hall, a resident room or an alcove."""

    kind: str
    x0: float
    y0: float
    x1: float
    y1: float

    @property
    def area(self) -> float:
        return (self.x1 - self.x0) * (self.y1 - self.y0)


@dataclass(frozen=True)
class Door:
    """A doorway: centre, clear width, and whether its wall runs along x ('h') or y ('v')."""

    x: float
    y: float
    width: float
    axis: str


@dataclass
class Layout:
    kind: str
    spaces: list[Space] = field(default_factory=list)
    walls: Shapes = field(default_factory=Shapes)
    doors: list[Door] = field(default_factory=list)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        xs = [v for s in self.spaces for v in (s.x0, s.x1)]
        ys = [v for s in self.spaces for v in (s.y0, s.y1)]
        return min(xs), min(ys), max(xs), max(ys)


def _u(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return float(rng.uniform(lo_hi[0], lo_hi[1]))


def _wall(lay: Layout, x0: float, y0: float, x1: float, y1: float,
          gaps: list[tuple[float, float]] = (), mat: str = "matte") -> None:
    """A straight wall from (x0, y0) to (x1, y1) with gaps [s0, s1] (metres from the start)."""
    length = math.hypot(x1 - x0, y1 - y0)
    if length <= 1e-9:
        return
    ux, uy = (x1 - x0) / length, (y1 - y0) / length
    s = 0.0
    for g0, g1 in sorted(gaps):
        if g0 > s + 1e-6:
            lay.walls.segment(x0 + ux * s, y0 + uy * s, x0 + ux * g0, y0 + uy * g0, mat)
        s = max(s, g1)
    if s < length - 1e-6:
        lay.walls.segment(x0 + ux * s, y0 + uy * s, x1, y1, mat)


def _door_leaf(lay: Layout, rng: np.random.Generator, cfg: WorldConfig, hinge: tuple[float, float],
               along: tuple[float, float], into: tuple[float, float], width: float) -> None:
    """An open door leaf hinged at `hinge`, swung into the room (`into`), away from the opening
    (`along` points from the hinge across the opening)."""
    if rng.random() >= cfg.door_leaf_p:
        return
    a = math.radians(rng.uniform(70.0, 100.0))  # opening angle from the closed position
    dx = math.cos(a) * along[0] + math.sin(a) * into[0]
    dy = math.cos(a) * along[1] + math.sin(a) * into[1]
    leaf = width * 0.95
    lay.walls.segment(hinge[0], hinge[1], hinge[0] + leaf * dx, hinge[1] + leaf * dy)


def _chunks(rng: np.random.Generator, length: float, width: tuple[float, float]) -> list[float]:
    """Room boundaries along a corridor side: 0 = b0 < b1 < ... = length."""
    bounds = [0.0]
    while length - bounds[-1] > width[1]:
        bounds.append(bounds[-1] + _u(rng, width))
    if length - bounds[-1] < 2.0 and len(bounds) > 1:
        bounds.pop()
    bounds.append(length)
    return bounds


def _corridor(lay: Layout, rng: np.random.Generator, cfg: WorldConfig, length: float,
              width: float, open_end: bool) -> None:
    """Corridor along x on [0, length] x [0, width] with resident rooms on both sides."""
    lay.spaces.append(Space("corridor", 0.0, 0.0, length, width))
    for side in (-1, 1):  # -1: rooms below y = 0, +1: rooms above y = width
        wall_y = 0.0 if side < 0 else width
        depth = _u(rng, cfg.room_depth)
        far_y = wall_y + side * depth
        bounds = _chunks(rng, length, cfg.room_width)
        gaps: list[tuple[float, float]] = []
        room_edges: set[float] = set()
        back_runs: list[tuple[float, float]] = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            if rng.random() < cfg.no_room_p or b - a < 2.0:
                continue
            dw = min(_u(rng, cfg.door_width), b - a - 0.6)
            d0 = float(rng.uniform(a + 0.3, b - 0.3 - dw))
            gaps.append((d0, d0 + dw))
            lay.doors.append(Door(d0 + dw / 2, wall_y, dw, "h"))
            y0, y1 = sorted((wall_y, far_y))
            lay.spaces.append(Space("room", a, y0, b, y1))
            room_edges.update((a, b))
            if back_runs and abs(back_runs[-1][1] - a) < 1e-9:
                back_runs[-1] = (back_runs[-1][0], b)
            else:
                back_runs.append((a, b))
            hinge_left = rng.random() < 0.5
            hinge = (d0, wall_y) if hinge_left else (d0 + dw, wall_y)
            along = (1.0, 0.0) if hinge_left else (-1.0, 0.0)
            _door_leaf(lay, rng, cfg, hinge, along, (0.0, float(side)), dw)
        _wall(lay, 0.0, wall_y, length, wall_y, gaps)
        for a, b in back_runs:
            _wall(lay, a, far_y, b, far_y)
        for x in sorted(room_edges):
            _wall(lay, x, wall_y, x, far_y)
    end_mat = "glass" if rng.random() < cfg.glass_wall_p else "matte"
    _wall(lay, 0.0, 0.0, 0.0, width, mat=end_mat)
    if not open_end:
        end_mat = "glass" if rng.random() < cfg.glass_wall_p else "matte"
        _wall(lay, length, 0.0, length, width, mat=end_mat)


def _hall(lay: Layout, rng: np.random.Generator, cfg: WorldConfig, x0: float, y0: float,
          w: float, d: float, west_gap: tuple[float, float] | None) -> None:
    """A hall [x0, x0 + w] x [y0, y0 + d]; `west_gap` (absolute y) opens it to a corridor.

    One to three more doorways lead to closed alcoves (a stub corridor or a store room), so that
    beams through them meet walls, not the void. One long wall may be glazed.
    """
    lay.spaces.append(Space("hall", x0, y0, x0 + w, y0 + d))
    x1, y1 = x0 + w, y0 + d
    glazed = rng.integers(0, 2) if rng.random() < cfg.glass_wall_p else None  # 0: south, 1: north
    gaps: dict[str, list[tuple[float, float]]] = {"s": [], "n": [], "e": [], "w": []}
    if west_gap is not None:
        gaps["w"].append((west_gap[0] - y0, west_gap[1] - y0))
    sides = [s for s in ("s", "n", "e", "w") if not (glazed == 0 and s == "s")
             and not (glazed == 1 and s == "n") and not (s == "w" and west_gap is not None)]
    for side in rng.choice(sides, size=min(len(sides), int(rng.integers(1, 4))), replace=False):
        side = str(side)
        length = w if side in ("s", "n") else d
        dw = _u(rng, cfg.door_width)
        s0 = float(rng.uniform(0.8, length - 0.8 - dw - 1.0))
        aw = dw + float(rng.uniform(0.4, 1.5))  # alcove width
        a0 = max(0.2, min(length - 0.2 - aw, s0 - float(rng.uniform(0.0, aw - dw))))
        depth = float(rng.uniform(2.0, 4.0))
        gaps[side].append((s0, s0 + dw))
        if side == "s":
            sp, door = Space("alcove", x0 + a0, y0 - depth, x0 + a0 + aw, y0), Door(x0 + s0 + dw / 2, y0, dw, "h")
        elif side == "n":
            sp, door = Space("alcove", x0 + a0, y1, x0 + a0 + aw, y1 + depth), Door(x0 + s0 + dw / 2, y1, dw, "h")
        elif side == "e":
            sp, door = Space("alcove", x1, y0 + a0, x1 + depth, y0 + a0 + aw), Door(x1, y0 + s0 + dw / 2, dw, "v")
        else:
            sp, door = Space("alcove", x0 - depth, y0 + a0, x0, y0 + a0 + aw), Door(x0, y0 + s0 + dw / 2, dw, "v")
        lay.spaces.append(sp)
        lay.doors.append(door)
        # the alcove's three own walls (the hall wall closes the fourth side)
        if side in ("s", "n"):
            _wall(lay, sp.x0, sp.y0, sp.x0, sp.y1)
            _wall(lay, sp.x1, sp.y0, sp.x1, sp.y1)
            far = sp.y0 if side == "s" else sp.y1
            _wall(lay, sp.x0, far, sp.x1, far)
        else:
            _wall(lay, sp.x0, sp.y0, sp.x1, sp.y0)
            _wall(lay, sp.x0, sp.y1, sp.x1, sp.y1)
            far = sp.x1 if side == "e" else sp.x0
            _wall(lay, far, sp.y0, far, sp.y1)
    _wall(lay, x0, y0, x1, y0, gaps["s"], "glass" if glazed == 0 else "matte")
    _wall(lay, x0, y1, x1, y1, gaps["n"], "glass" if glazed == 1 else "matte")
    _wall(lay, x1, y0, x1, y1, gaps["e"])
    _wall(lay, x0, y0, x0, y1, gaps["w"])


def generate_layout(rng: np.random.Generator, cfg: WorldConfig, kind: str | None = None) -> Layout:
    """A random floor plan of the given kind (or one drawn with `cfg.kind_weights`)."""
    if kind is None:
        p = np.asarray(cfg.kind_weights, dtype=np.float64)
        kind = KINDS[int(rng.choice(len(KINDS), p=p / p.sum()))]
    if kind not in KINDS:
        raise ValueError(f"unknown area kind '{kind}' (known: {', '.join(KINDS)})")
    lay = Layout(kind)
    if kind == "corridor":
        _corridor(lay, rng, cfg, _u(rng, cfg.corridor_length), _u(rng, cfg.corridor_width), False)
    elif kind == "hall":
        _hall(lay, rng, cfg, 0.0, 0.0, _u(rng, cfg.hall_width), _u(rng, cfg.hall_depth), None)
    else:
        length = _u(rng, cfg.corridor_length) * 0.75
        width = _u(rng, cfg.corridor_width)
        _corridor(lay, rng, cfg, length, width, True)
        d = _u(rng, cfg.hall_depth)
        y0 = width / 2 - d / 2 + float(rng.uniform(-0.25, 0.25)) * max(0.0, d - width - 1.0)
        _hall(lay, rng, cfg, length, y0, _u(rng, cfg.hall_width), d, (0.0, width))
    return lay
