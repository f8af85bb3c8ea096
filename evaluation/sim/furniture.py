"""Clutter of a care facility as the laser sees it at its height: legs, boxes and round things.

Every item is built in its own frame (x along its front, y away from the wall behind it) with a
footprint w x l, and placed by `Placer`, which keeps items from overlapping each other, doorways
and the walking lanes of corridors.

Laser height h (default 0.37 m, where every item is what it always was): a chair, a bench or a
raised bed seen at h >= 0.44 m is at its seat or frame (a closed box, not four legs); a coffee table
(0.40-0.45 m high) is not seen above 0.45 m; armchairs and sofas stand on short feet, seen as four
legs below 0.16 m. Every item draws the same random numbers at every height, so the areas are the
same whatever the laser height. `hard_negatives` adds door frames and thin poles (drip stands, coat
stands, standard lamps) from a separate generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evaluation.sim.config import DEFAULT_MOUNT_HEIGHT, ClutterVarietyConfig, WorldConfig
from evaluation.sim.layout import Layout, Space
from evaluation.sim.shapes import Shapes

H0 = DEFAULT_MOUNT_HEIGHT
SEAT_LEVEL = 0.44  # a laser at or above this height sees chair and bench seats, bed frames
COFFEE_TABLE_TOP = 0.45  # above this a coffee table is not seen
FEET_BELOW = 0.16  # below this armchairs and sofas show their feet


@dataclass
class Item:
    name: str
    w: float
    l: float
    shapes: Shapes


def _u(rng: np.random.Generator, a: float, b: float) -> float:
    return float(rng.uniform(a, b))


def _leg_mat(rng: np.random.Generator, cfg: WorldConfig) -> str:
    return "shiny" if rng.random() < cfg.shiny_p else "matte"


def _cloth(rng: np.random.Generator, cfg: WorldConfig) -> str:
    return "dark" if rng.random() < cfg.dark_p else "matte"


def _on_feet(w: float, l: float, mat: str, h: float) -> Shapes:
    """Upholstery: a closed box, or its four short feet when the laser is below the frame."""
    if h < FEET_BELOW:
        return Shapes().legs(0, 0, w, l, 0.025, "dark" if mat == "dark" else "matte", inset=0.04)
    return Shapes().box(0, 0, w, l, mat)


def chair(rng, cfg, h: float = H0) -> Item:
    s = _u(rng, 0.42, 0.5)
    legs = Shapes().legs(0, 0, s, s, _u(rng, 0.01, 0.018), _leg_mat(rng, cfg))
    if h >= SEAT_LEVEL:
        return Item("chair", s, s, Shapes().box(0, 0, s - 0.04, s - 0.04))
    return Item("chair", s, s, legs)


def armchair(rng, cfg, h: float = H0) -> Item:
    w, l = _u(rng, 0.7, 0.85), _u(rng, 0.7, 0.85)
    return Item("armchair", w, l, _on_feet(w, l, _cloth(rng, cfg), h))


def table(rng, cfg, h: float = H0) -> Item:
    if rng.random() < 0.3:  # round table on a pedestal
        d = _u(rng, 0.7, 1.0)
        return Item("table", d, d, Shapes().circle(0, 0, _u(rng, 0.04, 0.07), _leg_mat(rng, cfg)))
    w, l = _u(rng, 1.1, 1.8), _u(rng, 0.7, 0.9)
    return Item("table", w, l, Shapes().legs(0, 0, w, l, _u(rng, 0.02, 0.035)))


def table_group(rng, cfg, h: float = H0) -> Item:
    """A table with chairs pulled up to it on its long sides (and sometimes the ends)."""
    t = table(rng, cfg, h)
    sh = Shapes().extend(t.shapes)
    n_long = max(1, int(round(t.w / 0.6)))
    for side in (-1, 1):
        for k in range(n_long):
            if rng.random() < 0.25:
                continue  # a chair is missing (or a wheelchair will sit here)
            c = chair(rng, cfg, h)
            x = (k + 0.5) * t.w / n_long - t.w / 2 + _u(rng, -0.05, 0.05)
            y = side * (t.l / 2 + _u(rng, 0.05, 0.3))
            sh.extend(c.shapes.placed(x, y, _u(rng, -0.3, 0.3)))
    if t.w < 1.3 and rng.random() < 0.5:
        c = chair(rng, cfg, h)
        sh.extend(c.shapes.placed(t.w / 2 + 0.3, 0.0, _u(rng, -0.3, 0.3)))
    return Item("table_group", t.w + 0.8, t.l + 1.1, sh)


def sofa(rng, cfg, h: float = H0) -> Item:
    w, l = _u(rng, 1.5, 2.2), _u(rng, 0.8, 0.95)
    return Item("sofa", w, l, _on_feet(w, l, _cloth(rng, cfg), h))


def bed(rng, cfg, h: float = H0) -> Item:
    """A care bed: a closed base, or raised so that the laser sees its four castor posts."""
    w, l = _u(rng, 0.95, 1.05), _u(rng, 2.0, 2.2)
    if rng.random() < 0.5:
        return Item("bed", w, l, Shapes().box(0, 0, w, l))
    legs = Shapes().legs(0, 0, w, l, _u(rng, 0.025, 0.04), inset=0.05)
    return Item("bed", w, l, Shapes().box(0, 0, w, l) if h >= SEAT_LEVEL else legs)


def cabinet(rng, cfg, h: float = H0) -> Item:
    w, l = _u(rng, 0.8, 1.8), _u(rng, 0.45, 0.65)
    return Item("cabinet", w, l, Shapes().box(0, 0, w, l))


def nightstand(rng, cfg, h: float = H0) -> Item:
    s = _u(rng, 0.4, 0.5)
    return Item("nightstand", s, s, Shapes().box(0, 0, s, s))


def flower_pot(rng, cfg, h: float = H0) -> Item:
    r = _u(rng, 0.12, 0.3)
    return Item("pot", 2 * r, 2 * r, Shapes().circle(0, 0, r, "dark" if rng.random() < 0.3 else "matte"))


def bin_(rng, cfg, h: float = H0) -> Item:
    r = _u(rng, 0.13, 0.2)
    return Item("bin", 2 * r, 2 * r, Shapes().circle(0, 0, r, _leg_mat(rng, cfg)))


def trolley(rng, cfg, h: float = H0) -> Item:
    """A service trolley: four thin posts, or a closed laundry / meal cart."""
    w, l = _u(rng, 0.7, 1.0), _u(rng, 0.45, 0.6)
    if rng.random() < 0.6:
        return Item("trolley", w, l, Shapes().legs(0, 0, w, l, _u(rng, 0.01, 0.018),
                                                   _leg_mat(rng, cfg), inset=0.01))
    return Item("trolley", w, l, Shapes().box(0, 0, w, l, "shiny" if rng.random() < 0.3 else "matte"))


def bench(rng, cfg, h: float = H0) -> Item:
    w, l = _u(rng, 1.2, 1.8), _u(rng, 0.4, 0.5)
    if rng.random() < 0.5:
        return Item("bench", w, l, Shapes().box(0, 0, w, l, _cloth(rng, cfg)))
    sh = Shapes().legs(0, 0, w, l, 0.02, _leg_mat(rng, cfg))
    sh.circle(0, -l / 2 + 0.05, 0.02).circle(0, l / 2 - 0.05, 0.02)
    return Item("bench", w, l, Shapes().box(0, 0, w, l) if h >= SEAT_LEVEL else sh)


def coffee_table(rng, cfg, h: float = H0) -> Item:
    w, l = _u(rng, 0.8, 1.2), _u(rng, 0.45, 0.6)
    legs = Shapes().legs(0, 0, w, l, _u(rng, 0.015, 0.03))
    return Item("coffee_table", w, l, Shapes() if h > COFFEE_TABLE_TOP else legs)


def pillar(rng, cfg, h: float = H0) -> Item:
    if rng.random() < 0.5:
        r = _u(rng, 0.18, 0.3)
        return Item("pillar", 2 * r, 2 * r, Shapes().circle(0, 0, r))
    s = _u(rng, 0.35, 0.5)
    return Item("pillar", s, s, Shapes().box(0, 0, s, s))


class Placer:
    """Non-overlapping placement of footprints on a 0.1 m occupancy grid."""

    def __init__(self, lay: Layout, res: float = 0.1) -> None:
        x0, y0, x1, y1 = lay.bounds
        self.x0, self.y0, self.res = x0 - 0.5, y0 - 0.5, res
        self.w = int(math.ceil((x1 - x0 + 1.0) / res))
        self.h = int(math.ceil((y1 - y0 + 1.0) / res))
        self.used = np.zeros((self.h, self.w), bool)
        cx = self.x0 + (np.arange(self.w) + 0.5) * res
        cy = self.y0 + (np.arange(self.h) + 0.5) * res
        self._cx, self._cy = cx, cy
        self.placed: list[tuple[str, float, float, float, float, float]] = []
        for d in lay.doors:  # keep doorways and the floor just in front of and behind them free
            half_w, depth = d.width / 2 + 0.3, 1.3
            if d.axis == "h":
                self.reserve(d.x - half_w, d.y - depth, d.x + half_w, d.y + depth)
            else:
                self.reserve(d.x - depth, d.y - half_w, d.x + depth, d.y + half_w)

    def reserve(self, x0: float, y0: float, x1: float, y1: float) -> None:
        c0, c1 = np.searchsorted(self._cx, [x0, x1])
        r0, r1 = np.searchsorted(self._cy, [y0, y1])
        self.used[r0:r1, c0:c1] = True

    def _cells(self, x: float, y: float, w: float, l: float, yaw: float, margin: float):
        c, s = math.cos(yaw), math.sin(yaw)
        ext = 0.5 * (abs(c) * w + abs(s) * l) + margin, 0.5 * (abs(s) * w + abs(c) * l) + margin
        c0, c1 = np.searchsorted(self._cx, [x - ext[0], x + ext[0]])
        r0, r1 = np.searchsorted(self._cy, [y - ext[1], y + ext[1]])
        if c0 >= c1 or r0 >= r1:
            return None
        gx, gy = np.meshgrid(self._cx[c0:c1] - x, self._cy[r0:r1] - y)
        u = c * gx + s * gy
        v = -s * gx + c * gy
        inside = (np.abs(u) <= w / 2 + margin) & (np.abs(v) <= l / 2 + margin)
        return r0, r1, c0, c1, inside

    def try_place(self, item: Item, x: float, y: float, yaw: float, space: Space,
                  margin: float = 0.05) -> bool:
        """Place `item` at (x, y, yaw) if it lies inside `space` and overlaps nothing."""
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        ex, ey = 0.5 * (c * item.w + s * item.l), 0.5 * (s * item.w + c * item.l)
        if x - ex < space.x0 + 0.03 or x + ex > space.x1 - 0.03 or \
                y - ey < space.y0 + 0.03 or y + ey > space.y1 - 0.03:
            return False
        cells = self._cells(x, y, item.w, item.l, yaw, margin)
        if cells is None:
            return False
        r0, r1, c0, c1, inside = cells
        if (self.used[r0:r1, c0:c1] & inside).any():
            return False
        self.used[r0:r1, c0:c1] |= inside
        self.placed.append((item.name, x, y, yaw, item.w, item.l))
        return True

    def along_wall(self, rng: np.random.Generator, item: Item, space: Space,
                   tries: int = 20) -> tuple[float, float, float] | None:
        """Try to put the item with its back to one of the space's walls; return its pose."""
        for _ in range(tries):
            side = int(rng.integers(0, 4))
            gap = float(rng.uniform(0.02, 0.12))
            if side in (0, 1):  # south / north wall, item runs along x
                x = float(rng.uniform(space.x0 + item.w / 2, space.x1 - item.w / 2)) \
                    if space.x1 - space.x0 > item.w else None
                if x is None:
                    continue
                y = space.y0 + item.l / 2 + gap if side == 0 else space.y1 - item.l / 2 - gap
                yaw = 0.0 if side == 0 else math.pi
            else:
                y = float(rng.uniform(space.y0 + item.w / 2, space.y1 - item.w / 2)) \
                    if space.y1 - space.y0 > item.w else None
                if y is None:
                    continue
                x = space.x0 + item.l / 2 + gap if side == 2 else space.x1 - item.l / 2 - gap
                yaw = -math.pi / 2 if side == 2 else math.pi / 2
            yaw += float(rng.normal(0.0, 0.03))
            if self.try_place(item, x, y, yaw, space):
                return x, y, yaw
        return None

    def anywhere(self, rng: np.random.Generator, item: Item, space: Space, tries: int = 20,
                 margin: float = 0.05) -> tuple[float, float, float] | None:
        """Try random poses inside the space (mostly axis-aligned, sometimes askew)."""
        for _ in range(tries):
            x = float(rng.uniform(space.x0, space.x1))
            y = float(rng.uniform(space.y0, space.y1))
            yaw = float(rng.integers(0, 4)) * math.pi / 2
            yaw += float(rng.normal(0.0, 0.05 if rng.random() < 0.7 else 0.5))
            if self.try_place(item, x, y, yaw, space, margin):
                return x, y, yaw
        return None


def furnish(rng: np.random.Generator, cfg: WorldConfig, lay: Layout,
            h: float = H0) -> tuple[Shapes, Placer]:
    """All the clutter of a layout, placed space by space, as seen at laser height h."""
    placer = Placer(lay)
    out = Shapes()

    def put(item: Item, pose) -> None:
        if pose is not None:
            out.extend(item.shapes.placed(*pose))

    def count(mean: float) -> int:
        return int(rng.poisson(mean * cfg.clutter))

    for sp in lay.spaces:
        if sp.kind == "corridor":
            width = sp.y1 - sp.y0
            # keep a central walking lane free: only the strips along the walls take clutter
            lane = max(1.2, width - 1.2)
            mid = 0.5 * (sp.y0 + sp.y1)
            placer.reserve(sp.x0, mid - lane / 2, sp.x1, mid + lane / 2)
            length = sp.x1 - sp.x0
            for make, per_m in ((chair, 0.12), (flower_pot, 0.06), (trolley, 0.05), (bench, 0.03),
                                (bin_, 0.03), (cabinet, 0.02), (armchair, 0.02)):
                for _ in range(count(per_m * length)):
                    item = make(rng, cfg, h)
                    put(item, placer.along_wall(rng, item, sp))
        elif sp.kind == "hall":
            area = sp.area
            if area > 110 and rng.random() < 0.6:  # a row of pillars through the hall
                item = pillar(rng, cfg, h)
                n = max(2, int((sp.x1 - sp.x0) / 5.0))
                y = float(rng.uniform(sp.y0 + 2.5, sp.y1 - 2.5))
                for k in range(n):
                    x = sp.x0 + (k + 0.5) * (sp.x1 - sp.x0) / n
                    if placer.try_place(item, x, y, 0.0, sp):
                        out.extend(item.shapes.placed(x, y, 0.0))
            for make, per_m2, wall in ((table_group, 0.035, False), (sofa, 0.012, True),
                                       (armchair, 0.015, False), (flower_pot, 0.02, True),
                                       (cabinet, 0.01, True), (coffee_table, 0.008, False),
                                       (trolley, 0.008, False), (chair, 0.02, False),
                                       (bin_, 0.006, True)):
                for _ in range(count(per_m2 * area)):
                    item = make(rng, cfg, h)
                    pose = placer.along_wall(rng, item, sp) if wall else \
                        placer.anywhere(rng, item, sp, margin=0.45)
                    put(item, pose)
        elif sp.kind == "room":
            item = bed(rng, cfg, h)
            # head end against the back wall: the bed's long axis (l) is across the room depth
            put(item, placer.along_wall(rng, item, sp, tries=60))
            for make, n in ((nightstand, 1.0), (cabinet, 0.8), (chair, 1.0), (armchair, 0.5),
                            (table, 0.4), (flower_pot, 0.2), (trolley, 0.15)):
                for _ in range(count(n)):
                    item = make(rng, cfg, h)
                    pose = placer.along_wall(rng, item, sp) if make in (nightstand, cabinet) \
                        else placer.anywhere(rng, item, sp, margin=0.3)
                    put(item, pose)
        else:  # alcove / store: a few things along the walls
            for make, n in ((trolley, 0.8), (cabinet, 0.6), (chair, 0.5), (bin_, 0.3)):
                for _ in range(count(n)):
                    item = make(rng, cfg, h)
                    put(item, placer.along_wall(rng, item, sp))
    return out, placer


def door_frame(rng: np.random.Generator, lay: Layout, p: float) -> Shapes:
    """Jambs at both sides of a doorway (probability p per doorway): a frame as deep as the wall
    and a little proud of it, 4-8 cm wide, wood or painted steel. Seen end-on from the corridor it is
    the short, leg-like face at a wall end."""
    out = Shapes()
    for d in lay.doors:
        if rng.random() >= p:
            continue
        t, depth = _u(rng, 0.04, 0.08), _u(rng, 0.12, 0.22)
        mat = "shiny" if rng.random() < 0.3 else "matte"
        for side in (-1.0, 1.0):
            off = side * (d.width / 2 + t / 2)
            if d.axis == "h":
                out.box(d.x + off, d.y, t, depth, mat)
            else:
                out.box(d.x, d.y + off, depth, t, mat)
    return out


def pole(rng: np.random.Generator) -> Item:
    """A drip stand (chrome), coat stand or standard lamp: one thin pole at laser height."""
    kind = rng.random()
    if kind < 0.45:
        return Item("drip_stand", 0.55, 0.55, Shapes().circle(0, 0, _u(rng, 0.01, 0.016), "shiny"))
    if kind < 0.75:
        return Item("coat_stand", 0.45, 0.45, Shapes().circle(0, 0, _u(rng, 0.02, 0.03),
                                                             "dark" if rng.random() < 0.4 else "matte"))
    return Item("lamp", 0.35, 0.35, Shapes().circle(0, 0, _u(rng, 0.01, 0.015),
                                                   "shiny" if rng.random() < 0.5 else "matte"))


def hard_negatives(rng: np.random.Generator, cfg: ClutterVarietyConfig, lay: Layout, placer: Placer,
                   h: float = H0) -> Shapes:
    """Door frames and thin poles (hard negatives: leg-like), drawn from `rng` only. Poles take
    their footprint in `placer` (others keep clear of them); door frames stand in the wall line."""
    out = door_frame(rng, lay, cfg.door_frame_p) if cfg.door_frame_p > 0 else Shapes()
    if cfg.poles_per_100m2 > 0:
        for sp in lay.spaces:
            for _ in range(int(rng.poisson(cfg.poles_per_100m2 * sp.area / 100.0))):
                item = pole(rng)
                pose = placer.along_wall(rng, item, sp) if sp.kind == "corridor" or rng.random() < 0.5 \
                    else placer.anywhere(rng, item, sp, margin=0.2)
                if pose is not None:
                    out.extend(item.shapes.placed(*pose))
    return out
