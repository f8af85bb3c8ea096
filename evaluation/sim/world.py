"""A simulated area: floor plan + clutter as ray-castable primitives, and where things can move.

`generate_world` draws only from the generator it is given; the simulator gives it the "area"
stream spawned from `recording_seed(split, seed, k)`. The split is part of the seed material, so
train, validation and test never share an area (as the DROW splits do).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evaluation.sim.config import DEFAULT_MOUNT_HEIGHT, ClutterVarietyConfig, WorldConfig
from evaluation.sim.furniture import Placer, furnish, hard_negatives
from evaluation.sim.layout import Layout, generate_layout
from evaluation.sim.navigation import NavGrid, Planner

SPLITS: dict[str, int] = {"train": 1, "val": 2, "test": 3}
"""Seed-material code of each split: distinct codes give disjoint families of areas."""


def recording_seed(split: str, seed: int, k: int) -> np.random.SeedSequence:
    """Seed material of recording k of (split, seed); the recording's independent random streams
    (area, robot, odometry, agents, clock, sensor) spawn from it."""
    if split not in SPLITS:
        raise ValueError(f"unknown split '{split}' (known: {', '.join(SPLITS)})")
    if seed < 0 or k < 0:
        raise ValueError("seed and recording index must be >= 0")
    return np.random.SeedSequence([0xD80, SPLITS[split], int(seed), int(k)])


@dataclass
class World:
    """Static primitives (materials per primitive), the clearance grid, the planner and goals."""

    kind: str
    layout: Layout
    circles: np.ndarray
    circle_mat: np.ndarray
    segments: np.ndarray
    segment_mat: np.ndarray
    grid: NavGrid
    planner: Planner
    goals: np.ndarray  # planner node ids

    def goals_near(self, xy: np.ndarray, radius: float) -> np.ndarray:
        d = np.hypot(*(self.planner.node_xy[self.goals] - xy).T)
        return self.goals[d <= radius]


def _rasterise(placer: Placer, lay: Layout) -> np.ndarray:
    """Blocked cells: outside every space, on a wall, or under a piece of furniture."""
    h, w = placer.used.shape
    cx, cy = placer._cx, placer._cy
    inside = np.zeros((h, w), bool)
    for sp in lay.spaces:
        c0, c1 = np.searchsorted(cx, [sp.x0, sp.x1])
        r0, r1 = np.searchsorted(cy, [sp.y0, sp.y1])
        inside[r0:r1, c0:c1] = True
    blocked = ~inside
    res = placer.res
    for x0, y0, x1, y1, _ in lay.walls.segments:
        n = max(2, int(math.hypot(x1 - x0, y1 - y0) / (res / 3)) + 1)
        t = np.linspace(0.0, 1.0, n)
        col = np.floor((x0 + t * (x1 - x0) - placer.x0) / res).astype(np.intp)
        row = np.floor((y0 + t * (y1 - y0) - placer.y0) / res).astype(np.intp)
        ok = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        blocked[row[ok], col[ok]] = True
    for _, x, y, yaw, iw, il in placer.placed:
        cells = placer._cells(x, y, iw, il, yaw, 0.0)
        if cells is not None:
            r0, r1, c0, c1, inside_item = cells
            blocked[r0:r1, c0:c1] |= inside_item
    return blocked


def generate_world(rng: np.random.Generator, cfg: WorldConfig, kind: str | None = None,
                   height: float = DEFAULT_MOUNT_HEIGHT, clutter: ClutterVarietyConfig | None = None,
                   extras_rng: np.random.Generator | None = None) -> World:
    """A random care-facility area with its clutter, ready to ray-cast and to move in.

    `height` is the laser height the clutter's cross-sections are taken at; `clutter` adds hard
    negatives (door frames, poles) drawn from `extras_rng` only, after everything `rng` draws."""
    lay = generate_layout(rng, cfg, kind)
    clutter_shapes, placer = furnish(rng, cfg, lay, height)
    if clutter is not None and clutter != ClutterVarietyConfig():
        if extras_rng is None:
            raise ValueError("generate_world: clutter variety needs extras_rng")
        clutter_shapes.extend(hard_negatives(extras_rng, clutter, lay, placer, height))
    clutter = clutter_shapes
    shapes = lay.walls.placed(0.0, 0.0, 0.0).extend(clutter)
    circles, cmat, segments, smat = shapes.arrays()
    grid = NavGrid(placer.x0, placer.y0, placer.res, _rasterise(placer, lay))
    planner = Planner(grid, cfg.plan_grid_m, cfg.plan_clearance)
    goals = []
    for sp in lay.spaces:
        xy = planner.node_xy
        inside = np.flatnonzero((xy[:, 0] > sp.x0) & (xy[:, 0] < sp.x1)
                                & (xy[:, 1] > sp.y0) & (xy[:, 1] < sp.y1))
        if inside.size == 0:
            continue
        n = int(np.clip(sp.area / 8.0, 1, 10))
        goals.extend(rng.choice(inside, size=min(n, inside.size), replace=False).tolist())
    goals_arr = np.unique(np.asarray(goals, dtype=np.intp))
    return World(lay.kind, lay, circles, cmat, segments, smat, grid, planner, goals_arr)
