"""Robust point-to-line ICP of 2D laser points onto a reference scan's surfaces.

Shared by the mount estimate (`fusion.mount_estimate`: one laser onto another) and the laser
odometry (`fusion.scan_odometry`: a scan onto an earlier one of the same laser). The reference's
points get the normal of the line through their neighbours (corners and lone points get none and
take no correspondence); `icp` then solves, by Gauss-Newton with Huber weights, for the pose
(x, y, yaw) that puts the points on those lines, one loop per correspondence gate, the gates
shrinking to the inlier distance.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from drow_detect.poses import Pose, transform_points, wrap_angle
from drow_detect.scan import Scan


@dataclass(frozen=True)
class IcpParams:
    """The knobs of one ICP solve."""

    gates_m: tuple[float, ...] = (1.0, 0.5, 0.3, 0.15)
    """Stages: correspondences farther than the gate are ignored; the last is the inlier
    distance."""
    huber_m: float = 0.05
    max_iterations: int = 60
    """Per stage."""
    tolerance: float = 1e-4
    """Converged: the step moves the points by less than this (m), or the pose cycles (a few
    correspondences flipping) within it."""
    lever_m: float = 10.0
    """A yaw step counts as moving a point this far away by its arc (for `tolerance`)."""


def points_in_range(scan: Scan, min_range_m: float, max_range_m: float) -> np.ndarray:
    """The scan's points (N, 2) with a return inside [min_range_m, max_range_m]."""
    pts = scan.points()
    r = np.hypot(pts[:, 0], pts[:, 1])
    return pts[(r >= min_range_m) & (r <= max_range_m)]


def line_normals(points: np.ndarray, beam_step: float) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (N, 2) of the local line through each point's neighbours, and whether the
    neighbourhood is a line at all (enough close neighbours, thin spread: not a corner)."""
    n = len(points)
    k = min(7, n)
    d, idx = cKDTree(points).query(points, k=k)
    rng = np.hypot(points[:, 0], points[:, 1])
    radius = np.maximum(0.3, 4.0 * rng * beam_step)
    near = d <= radius[:, None]
    w = near.astype(np.float64)
    cnt = w.sum(1)
    nb = points[idx]
    mean = (nb * w[..., None]).sum(1) / cnt[:, None]
    dev = (nb - mean[:, None, :]) * w[..., None]
    cov = np.einsum("nki,nkj->nij", dev, nb - mean[:, None, :]) / cnt[:, None, None]
    evals, evecs = np.linalg.eigh(cov)
    normal = evecs[:, :, 0]
    ok = (cnt >= 4) & (evals[:, 0] <= 0.05 * np.maximum(evals[:, 1], 1e-12))
    return normal, ok


@dataclass(eq=False)
class Matchable:
    """Reference points with their normals and KD-tree, and the points to fit onto them (in
    their own frame)."""

    ref: np.ndarray
    normals: np.ndarray
    line: np.ndarray
    tree: cKDTree
    laser: np.ndarray

    @classmethod
    def build(cls, ref: np.ndarray, laser: np.ndarray, beam_step: float, **extra: Any
              ) -> "Matchable":
        """`beam_step`: the reference laser's angle increment (rad, its absolute value);
        `extra`: a subclass's own fields."""
        normals, line = line_normals(ref, beam_step)
        return cls(ref, normals, line, cKDTree(ref), laser, **extra)


@dataclass
class Fit:
    pose: Pose
    converged: bool
    iterations: int


def matches(m: Matchable, pose: Pose, gate: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(mask over the points, rotated points u, moved points p, matched normals, residuals)
    of the correspondences within `gate` on a line-like reference neighbourhood."""
    u = transform_points((0.0, 0.0, pose[2]), m.laser)
    p = u + np.array(pose[:2])
    d, idx = m.tree.query(p, distance_upper_bound=gate)
    ok = np.isfinite(d)
    ok[ok] &= m.line[idx[ok]]
    n = m.normals[idx[ok]]
    r = np.einsum("ij,ij->i", n, p[ok] - m.ref[idx[ok]])
    return ok, u[ok], p[ok], n, r


def moved(step: Sequence[float], params: IcpParams) -> float:
    """How far a pose change moves a point at `params.lever_m`, about (m)."""
    return math.hypot(step[0], step[1]) + abs(wrap_angle(step[2])) * params.lever_m


def icp(ms: Sequence[Matchable], start: Pose, params: IcpParams,
        gates: Iterable[float] | None = None) -> Fit:
    """Robust point-to-line ICP pooled over `ms`, one Gauss-Newton loop per gate."""
    pose = start
    converged, it = False, 0
    for gate in (params.gates_m if gates is None else gates):
        converged = False
        history: list[Pose] = []
        for it in range(1, params.max_iterations + 1):
            h, g = np.zeros((3, 3)), np.zeros(3)
            for m in ms:
                _, u, _, n, r = matches(m, pose, gate)
                jac = np.column_stack([n[:, 0], n[:, 1], n[:, 1] * u[:, 0] - n[:, 0] * u[:, 1]])
                w = np.minimum(1.0, params.huber_m / np.maximum(np.abs(r), 1e-12))
                h += jac.T @ (jac * w[:, None])
                g += jac.T @ (w * r)
            if np.trace(h) == 0.0:
                return Fit(pose, False, it)
            step = -np.linalg.solve(h + 1e-9 * np.trace(h) * np.eye(3), g)
            history.append(pose)
            pose = (pose[0] + step[0], pose[1] + step[1], wrap_angle(pose[2] + step[2]))
            if moved(step, params) < params.tolerance:
                converged = True
                break
            # a limit cycle: a few correspondences flip back and forth; take its mean
            back = next((k for k in (2, 3, 4) if len(history) >= k and moved(
                np.subtract(pose, history[-k]), params) < params.tolerance), None)
            if back is not None:
                cyc = np.array(history[-back:])
                yaw = pose[2] + float(np.mean([wrap_angle(c - pose[2]) for c in cyc[:, 2]]))
                pose = (float(cyc[:, 0].mean()), float(cyc[:, 1].mean()), wrap_angle(yaw))
                converged = True
                break
    return Fit(pose, converged, it)


def constraint(normals: np.ndarray) -> float:
    """The smallest eigenvalue of the mean outer product of matched normals: near 0 when the
    surfaces are all parallel (one straight wall fixes the pose in one direction only)."""
    if len(normals) == 0:
        return 0.0
    return float(np.linalg.eigvalsh(normals.T @ normals / len(normals))[0])
