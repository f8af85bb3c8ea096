"""Tiny synthetic annotated DROW data for tests: a wall with disc-shaped wheelchairs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drow_detect.data.drow_dataset import DrowRecordingWriter
from drow_detect.data.ground_truth import Annotations
from drow_detect.scan import DROW_N_BEAMS, Scan


def synthetic_split(folder: Path, n_scans: int, seed: int) -> Path:
    """Scans of a wall at 6 m with disc-shaped objects (r 0.3 m) annotated as wheelchairs."""
    rng = np.random.default_rng(seed)
    ref = Scan.drow(np.zeros(DROW_N_BEAMS))
    with DrowRecordingWriter(folder, f"synthetic-{seed}") as w:
        for i in range(n_scans):
            r = np.full(DROW_N_BEAMS, 6.0) + rng.normal(0, 0.01, DROW_N_BEAMS)
            centres = []
            for _ in range(2):
                ro, po = rng.uniform(1.5, 4.5), rng.uniform(-1.5, 1.5)
                cx, cy = ro * math.cos(po), ro * math.sin(po)
                a = ref.angles
                # ray/disc intersection: distance along each beam to a disc of radius 0.3
                b = cx * np.cos(a) + cy * np.sin(a)
                c = cx * cx + cy * cy - 0.09
                disc = b * b - c
                hit = (disc > 0) & (b > 0)
                r = np.where(hit, np.minimum(r, b - np.sqrt(np.where(hit, disc, 0))), r)
                centres.append((ro, po))
            ann = Annotations(i, {"wheelchair": np.array(centres), "walker": np.zeros((0, 2)),
                                  "person": np.zeros((0, 2))})
            w.add(Scan.drow(r, stamp=i * 0.08, seq=i), annotations=ann)
    return folder




def cast_discs(pose: tuple[float, float, float], discs: np.ndarray, wall_x: float = 8.0
               ) -> np.ndarray:
    """DROW-geometry ranges seen from laser `pose` (x, y, phi) in a static world: discs (k, 3)
    of (cx, cy, radius) and a wall x = `wall_x` (no return where a beam meets neither)."""
    ref = Scan.drow(np.zeros(DROW_N_BEAMS))
    a = ref.angles + pose[2]
    ux, uy = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(ux > 1e-9, (wall_x - pose[0]) / ux, np.inf)
    for cx, cy, rad in discs:
        dx, dy = cx - pose[0], cy - pose[1]
        b = dx * ux + dy * uy
        disc = b * b - (dx * dx + dy * dy - rad * rad)
        hit = (disc > 0) & (b > 0)
        r = np.where(hit, np.minimum(r, b - np.sqrt(np.where(hit, disc, 0.0))), r)
    return np.where(np.isfinite(r) & (r < 29.0), r, np.nan)


def moving_split(folder: Path, n_scans: int, seed: int, speed: float = 1.0,
                 turn: float = 0.3, dt: float = 0.08, annotate_every: int = 1,
                 mount: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 true_odometry: bool = True) -> Path:
    """A robot driving (`speed` m/s, turning `turn` rad/s) past static discs annotated as
    wheelchairs, with its base odometry in `.odom2` (the true pose, or with `true_odometry`
    False a robot that claims to stand still); the laser sits at `mount` on the base."""
    rng = np.random.default_rng(seed)
    discs = np.column_stack([rng.uniform(2.0, 6.0, 6), rng.uniform(-3.0, 3.0, 6),
                             np.full(6, 0.3)])
    with DrowRecordingWriter(folder, f"moving-{seed}") as w:
        for i in range(n_scans):
            t = i * dt
            phi = turn * t
            base = (speed * t * math.cos(phi), speed * t * math.sin(phi), phi)
            c, s = math.cos(phi), math.sin(phi)
            laser = (base[0] + c * mount[0] - s * mount[1], base[1] + s * mount[0] + c * mount[1],
                     phi + mount[2])
            r = cast_discs(laser, discs)
            ann = None
            if i % annotate_every == 0:
                cl, sl = math.cos(laser[2]), math.sin(laser[2])
                dx, dy = discs[:, 0] - laser[0], discs[:, 1] - laser[1]
                lx, ly = cl * dx + sl * dy, -sl * dx + cl * dy
                ok = lx > 0.5
                centres = np.column_stack([np.hypot(lx, ly), np.arctan2(ly, lx)])[ok]
                ann = Annotations(i, {"wheelchair": centres, "walker": np.zeros((0, 2)),
                                      "person": np.zeros((0, 2))})
            w.add(Scan.drow(r, stamp=100.0 + t, seq=i),
                  odom=base if true_odometry else (0.0, 0.0, 0.0), annotations=ann)
    return folder
