"""Per-frame matching of detections to ground-truth centres within a radius R.

A detection can match a ground-truth centre at Euclidean distance <= R; a centre takes at most
one detection and a detection at most one centre. At a score threshold t the true positives of a
frame are a *maximum-cardinality* matching among the detections with score >= t (the count that
the Hungarian method on "within R" finds).

Exact for every threshold in one pass: with the detections in decreasing score order, add them
one at a time and search an augmenting path from each new one (Kuhn's algorithm). A detection
that finds a path raises the matching size by one and stays matched for good; one that finds
none never will (the matched detections are the greedy basis of the transversal matroid), so
after every prefix the matching is maximum for that prefix. The per-detection increments
(`prefix_gains`) therefore give the exact TP count at every threshold as a cumulative sum, with
ties in score handled by summing over the whole tie group. Which detections end up matched
prefers higher-scored ones; among the assignments of those, `assign` picks the one with the
least total distance ("prefer higher-scored detections, then closer").
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment


EPS_M = 1e-9
"""Slack on "within R" (a nanometre): absorbs the round-off of polar <-> Cartesian conversions."""


def within(dist: np.ndarray, radius: float) -> np.ndarray:
    """Bool mask of the pairs that may match: distance <= R (plus `EPS_M`)."""
    return dist <= radius + EPS_M


def distances(det_xy: np.ndarray, gt_xy: np.ndarray) -> np.ndarray:
    """(D, G) Euclidean distances between detections and ground-truth centres."""
    det_xy = np.asarray(det_xy, dtype=np.float64).reshape(-1, 2)
    gt_xy = np.asarray(gt_xy, dtype=np.float64).reshape(-1, 2)
    return np.hypot(det_xy[:, None, 0] - gt_xy[None, :, 0], det_xy[:, None, 1] - gt_xy[None, :, 1])


def prefix_gains(adj: np.ndarray) -> np.ndarray:
    """Per detection (rows, in processing order) 1 if adding it grows the maximum matching.

    `adj` (D, G) bool: detection i may match centre j. ``cumsum(prefix_gains(adj))[k]`` is the
    maximum matching size among detections 0..k.
    """
    gains, _ = _kuhn(adj)
    return gains


def _kuhn(adj: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Incremental augmenting paths; returns (gains (D,) int8, match_of_gt (G,) det or -1)."""
    n_det, n_gt = adj.shape
    gains = np.zeros(n_det, dtype=np.int8)
    match_of_gt = [-1] * n_gt
    if n_det == 0 or n_gt == 0:
        return gains, match_of_gt
    nbrs = [np.flatnonzero(row).tolist() for row in adj]
    for i in range(n_det):
        if not nbrs[i]:
            continue
        free = next((j for j in nbrs[i] if match_of_gt[j] < 0), -1)
        if free >= 0:  # the common case: a free centre in reach, no search needed
            match_of_gt[free] = i
            gains[i] = 1
            continue
        if _augment(i, nbrs, match_of_gt, n_gt):
            gains[i] = 1
    return gains, match_of_gt


def _augment(start: int, nbrs: list[list[int]], match_of_gt: list[int], n_gt: int) -> bool:
    """Iterative DFS for an augmenting path from detection `start`; flips it when found."""
    seen = [False] * n_gt
    # stack of (detection, index of the next neighbour to try); path[k] = centre used at depth k
    stack = [(start, 0)]
    path: list[int] = []
    while stack:
        det, k = stack[-1]
        if k >= len(nbrs[det]):
            stack.pop()
            if path:
                path.pop()
            continue
        stack[-1] = (det, k + 1)
        j = nbrs[det][k]
        if seen[j]:
            continue
        seen[j] = True
        owner = match_of_gt[j]
        if owner < 0:  # free centre: flip the path start -> ... -> j
            path.append(j)
            for (d, _), g in zip(stack, path):
                match_of_gt[g] = d
            return True
        path.append(j)
        stack.append((owner, 0))
    return False


def max_matching_size(adj: np.ndarray) -> int:
    """Size of a maximum matching of the bipartite graph `adj` (D, G) bool."""
    return int(prefix_gains(adj).sum())


def assign(det_xy: np.ndarray, gt_xy: np.ndarray, radius: float,
           order: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Matched pairs (det indices, gt indices) of one frame: maximum cardinality within `radius`,
    preferring detections earlier in `order` (default: given order; pass decreasing score), then
    the least total distance."""
    d = distances(det_xy, gt_xy)
    if order is None:
        order = np.arange(d.shape[0])
    adj = within(d[order], radius)
    gains, _ = _kuhn(adj)
    chosen = np.asarray(order)[gains.astype(bool)]
    if chosen.size == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    sub = d[chosen]
    # every chosen detection can be matched at once; a cost above any sum of real distances
    # on the pairs outside R makes the optimum use only pairs within R
    ok_pairs = within(sub, radius)
    big = (radius + EPS_M) * (chosen.size + 1) + 1.0
    cost = np.where(ok_pairs, sub, big)
    rows, cols = linear_sum_assignment(cost)
    ok = ok_pairs[rows, cols]
    if not ok.all():  # cannot happen: the chosen detections have a perfect matching within R
        raise AssertionError("assignment left a chosen detection unmatched")
    return chosen[rows], cols
