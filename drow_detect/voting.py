"""DROW voting: windows vote for object centres on a grid; blurred local maxima are detections.

A window votes when its object probability ``1 - p(background)`` exceeds T. Its vote adds
``p(object)`` to a class-agnostic grid and ``q_c = w_c p(c) / sum_i w_i p(i)`` (i over background
and classes) to each class grid. Grids are blurred with a Gaussian (sigma in cells, scipy's
sampled, truncated, normalised kernel, zero outside); local maxima of the blurred agnostic grid
are detections at the cell centre. Their class is the class grid with the largest blurred value
there, their class probabilities those values normalised to sum 1.

Per-class offsets (`network.offsets: per_class`): a window predicts a centre per class, and
its vote is split among them: the class-c part lands at its class-c centre with weight
``p(object) q_c / sum_i q_i`` in the agnostic grid and ``q_c`` in the class-c grid. Where all
centres coincide this is the one vote above.

Position: with `refine_peaks` a detection sits at the sub-cell maximum of a Gaussian fitted
through the peak cell and its neighbours along each axis (not in the paper, which puts it at the
cell centre), so detections move smoothly with their votes.

Resolution: a vote weighs ``|angle_increment| / reference_increment_deg`` (the angle of the beam
it comes from, 1 at DROW's 0.5 deg), so a 0.25 deg laser's twice as many beams on an object add
up to the evidence of a 0.5 deg laser's (`vote_weight`).

Score: with ``v`` the blurred agnostic value in votes (a lone vote of weight 1 peaks at v = 1),
``score = 1 - exp(-v / score_scale)``: in [0, 1), and monotone in the evidence (more votes, or
more confident ones, nearer the cell, give a higher score).

Speed: votes are split into groups too far apart to interact (no blurred mass or maximum of one
reaches the other) and each group gets a grid over its own bounding box. The blur is separable,
so the blurred grid is computed straight from the votes as one small matrix product (equal to
`scipy.ndimage.gaussian_filter` of the vote grid with ``mode="constant"``); the class grids are
only evaluated at the detected cells.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter

from drow_detect.config import BACKGROUND, VotingConfig


@dataclass(frozen=True)
class GridDetections:
    """Detections of one scan as arrays: xy (D, 2) laser frame, score (D,), probs (D, C)."""

    xy: np.ndarray
    score: np.ndarray
    probs: np.ndarray

    @property
    def label(self) -> np.ndarray:
        """Index into the class list of each detection's class."""
        return np.argmax(self.probs, axis=1) if len(self.probs) else np.zeros(0, dtype=np.intp)

    @classmethod
    def empty(cls, n_classes: int) -> "GridDetections":
        return cls(np.zeros((0, 2)), np.zeros(0), np.zeros((0, n_classes)))


MAX_VOTE_RANGE_M = 1.0e6
"""Votes farther than this (m) from the laser are dropped: no laser reaches it, and the vote
grid's integer cells would overflow."""

def blur_kernel(cfg: VotingConfig) -> np.ndarray:
    """The 1-D kernel scipy's `gaussian_filter` uses: radius ``int(truncate * sigma + 0.5)``."""
    radius = int(cfg.blur_truncate * cfg.blur_sigma + 0.5)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    k = np.exp(-0.5 * (x / cfg.blur_sigma) ** 2)
    return k / k.sum()


def class_vote_weights(probs: np.ndarray, classes: Sequence[str], cfg: VotingConfig) -> np.ndarray:
    """q (M, C): ``w_c p(c) / sum_i w_i p(i)`` over background + classes, the background dropped."""
    w = np.array([cfg.class_weights[BACKGROUND]] + [cfg.class_weights[c] for c in classes])
    wp = probs * w
    total = wp.sum(axis=1, keepdims=True)
    return wp[:, 1:] / np.where(total > 0, total, 1.0)


def _split_per_class(xy: np.ndarray, p_obj: np.ndarray, q: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-class centres xy (M, C, 2) as M C votes: (M C, 2) centres, agnostic weights
    ``p_obj q_c / sum_i q_i`` and class weights with only ``q_c`` in column c (class-major
    within each window)."""
    m, c = q.shape
    total = q.sum(axis=1, keepdims=True)
    share = np.where(total > 0, q / np.where(total > 0, total, 1.0), 1.0 / c)
    q_split = np.zeros((m, c, c))
    q_split[:, np.arange(c), np.arange(c)] = q
    return xy.reshape(m * c, 2), (p_obj[:, None] * share).reshape(-1), q_split.reshape(m * c, c)


def _groups(cells: np.ndarray, gap: int) -> list[np.ndarray]:
    """Index sets of votes whose cells are more than `gap` apart (in x, then in y) from the rest."""
    out = []
    order = np.argsort(cells[:, 0], kind="stable")
    splits = np.nonzero(np.diff(cells[order, 0]) > gap)[0] + 1
    for part in np.split(order, splits):
        sub = part[np.argsort(cells[part, 1], kind="stable")]
        inner = np.nonzero(np.diff(cells[sub, 1]) > gap)[0] + 1
        out.extend(np.split(sub, inner))
    return out


def _kernel_rows(pos: np.ndarray, size: int, kernel: np.ndarray) -> np.ndarray:
    """(V, size): kernel weight of each vote (cell index `pos`) at every cell of one axis."""
    radius = len(kernel) // 2
    d = np.arange(size)[None, :] - pos[:, None] + radius
    inside = (d >= 0) & (d <= 2 * radius)
    return np.where(inside, kernel[np.clip(d, 0, 2 * radius)], 0.0)


def _subcell(grid: np.ndarray, pi: np.ndarray, pj: np.ndarray, along_j: int) -> np.ndarray:
    """Sub-cell offset (in cells, within +-0.5) of the maxima at (pi, pj) along one axis: the
    vertex of the parabola through the logs of the peak and its two neighbours (exact for a
    Gaussian peak). The grid's margin keeps the neighbours inside it."""
    di, dj = (0, 1) if along_j else (1, 0)
    lo = np.log(np.maximum(grid[pi - di, pj - dj], 1e-300))
    mid = np.log(np.maximum(grid[pi, pj], 1e-300))
    hi = np.log(np.maximum(grid[pi + di, pj + dj], 1e-300))
    curv = lo - 2.0 * mid + hi
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(curv < 0, 0.5 * (lo - hi) / curv, 0.0)
    return np.clip(off, -0.5, 0.5)


def _one_per_plateau(grid: np.ndarray, pi: np.ndarray, pj: np.ndarray) -> np.ndarray:
    """(D,) bool: drop a maximum whose equal-valued neighbour is also a maximum earlier in
    (row, column) order, so that a plateau of equal maxima gives one detection."""
    peak = set(zip(pi.tolist(), pj.tolist()))
    keep = np.ones(pi.size, dtype=bool)
    for k, (i, j) in enumerate(zip(pi.tolist(), pj.tolist())):
        for a, b in ((i - 1, j - 1), (i - 1, j), (i - 1, j + 1), (i, j - 1)):
            if (a, b) in peak and grid[a, b] == grid[i, j]:
                keep[k] = False
                break
    return keep


def vote_weight(angle_increment: float, cfg: VotingConfig) -> float:
    """The weight of each vote of a scan with this increment (rad): the angle a beam covers
    against `reference_increment_deg`; 1 when the reference is 0 (the paper)."""
    if cfg.reference_increment_deg <= 0:
        return 1.0
    return abs(float(angle_increment)) / np.deg2rad(cfg.reference_increment_deg)


def vote(xy: np.ndarray, probs: np.ndarray, classes: Sequence[str],
         cfg: VotingConfig, weight: float = 1.0) -> GridDetections:
    """Detections from the votes of one scan's windows.

    xy (M, 2): each window's predicted centre (laser frame, m), or (M, C, 2) one per class;
    probs (M, 1 + C): its softmax (background first); `weight`: of every vote (`vote_weight`).
    Detections come sorted by decreasing score.
    """
    n_classes = len(classes)
    probs = np.asarray(probs, dtype=np.float64)
    xy = np.asarray(xy, dtype=np.float64)
    p_obj = 1.0 - probs[:, 0]
    # a vote beyond MAX_VOTE_RANGE_M cannot be placed on the integer grid (int64 cells wrap
    # around near 1e18 m); a reading that far is a fault, never an object
    finite = np.isfinite(xy).all(axis=-1) & (np.abs(xy) <= MAX_VOTE_RANGE_M).all(axis=-1)
    voting = (p_obj > cfg.threshold) & (finite if xy.ndim == 2 else finite.all(axis=1))
    if not voting.any():
        return GridDetections.empty(n_classes)
    xy, probs, p_obj = xy[voting], probs[voting], p_obj[voting] * weight
    q = class_vote_weights(probs, classes, cfg)
    if xy.ndim == 3:
        xy, p_obj, q = _split_per_class(xy, p_obj, q)
    cells = np.floor(xy / cfg.cell_size).astype(np.int64)
    kernel = blur_kernel(cfg)
    radius = len(kernel) // 2
    unit_peak = kernel[radius] ** 2          # blurred peak of a lone vote of weight 1
    half_nms = cfg.nms_size // 2
    margin = radius + half_nms + 1
    found_xy, found_v, found_p = [], [], []
    for idx in _groups(cells, gap=2 * margin):
        c = cells[idx]
        lo = c.min(axis=0) - margin
        shape = tuple(int(s) for s in c.max(axis=0) - lo + margin + 1)
        local = c - lo
        # Separable blur straight from the votes: blurred = Ax^T diag(p) Ay, with Ax[v, i] the
        # kernel weight of vote v at row i (zero beyond the kernel's radius). This equals
        # scipy's gaussian_filter(mode="constant") of the vote grid, without building it.
        ax = _kernel_rows(local[:, 0], shape[0], kernel)
        ay = _kernel_rows(local[:, 1], shape[1], kernel)
        blurred = (ax * p_obj[idx, None]).T @ ay
        peaks = (blurred == maximum_filter(blurred, size=cfg.nms_size, mode="constant")) & (
            blurred >= max(cfg.min_peak * unit_peak, 1e-12))
        pi, pj = np.nonzero(peaks)
        if pi.size == 0:
            continue
        if cfg.refine_peaks and pi.size > 1:  # a plateau's equal maxima refine to one point
            keep = _one_per_plateau(blurred, pi, pj)
            pi, pj = pi[keep], pj[keep]
        # Blurred class grids at the peaks only, from the same kernel rows.
        cls_val = (ax[:, pi] * ay[:, pj]).T @ q[idx]              # (D, C)
        total = cls_val.sum(axis=1, keepdims=True)
        found_p.append(cls_val / np.where(total > 0, total, 1.0))
        found_v.append(blurred[pi, pj] / unit_peak)
        at = np.stack([pi, pj], axis=1) + 0.5
        if cfg.refine_peaks:
            at = at + np.stack([_subcell(blurred, pi, pj, 0), _subcell(blurred, pi, pj, 1)], axis=1)
        found_xy.append((at + lo) * cfg.cell_size)
    if not found_v:
        return GridDetections.empty(n_classes)
    v = np.concatenate(found_v)
    order = np.argsort(-v, kind="stable")
    score = 1.0 - np.exp(-v / cfg.score_scale)
    return GridDetections(np.concatenate(found_xy)[order], score[order],
                          np.concatenate(found_p)[order])
