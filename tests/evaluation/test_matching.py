"""The incremental matcher against brute-force enumeration of all assignments."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from evaluation.matching import assign, distances, max_matching_size, prefix_gains


def brute_max(adj: np.ndarray) -> int:
    """Largest number of disjoint (det, gt) pairs, by trying every injective assignment."""
    n_det, n_gt = adj.shape
    best = 0
    # each detection takes one centre or none (-1)
    for choice in itertools.product(range(-1, n_gt), repeat=n_det):
        used = [j for j in choice if j >= 0]
        if len(used) != len(set(used)):
            continue
        if all(j < 0 or adj[i, j] for i, j in enumerate(choice)):
            best = max(best, len(used))
    return best


def all_max_matchings(adj: np.ndarray) -> list[tuple[int, ...]]:
    n_det, n_gt = adj.shape
    size = brute_max(adj)
    out = []
    for choice in itertools.product(range(-1, n_gt), repeat=n_det):
        used = [j for j in choice if j >= 0]
        if (len(used) == size and len(used) == len(set(used))
                and all(j < 0 or adj[i, j] for i, j in enumerate(choice))):
            out.append(choice)
    return out


def lsa_count(dist: np.ndarray, radius: float) -> int:
    """Hungarian on "within R" (scipy), as an independent reference."""
    if dist.size == 0:
        return 0
    cost = np.where(dist <= radius, 0.0, 1.0)
    r, c = linear_sum_assignment(cost)
    return int((dist[r, c] <= radius).sum())


def random_frame(rng, n_det_max=6, n_gt_max=4, side=2.0):
    det = rng.uniform(0, side, size=(rng.integers(0, n_det_max + 1), 2))
    gt = rng.uniform(0, side, size=(rng.integers(0, n_gt_max + 1), 2))
    return det, gt


def test_prefix_gains_equal_brute_force_at_every_prefix():
    rng = np.random.default_rng(1)
    checked_conflicts = 0
    for _ in range(400):
        det, gt = random_frame(rng)
        dist = distances(det, gt)
        for radius in (0.3, 0.7, 1.2):
            adj = dist <= radius
            cum = np.cumsum(prefix_gains(adj))
            for k in range(len(det)):
                assert cum[k] == brute_max(adj[:k + 1]), (det, gt, radius, k)
                assert cum[k] == lsa_count(dist[:k + 1], radius)
            if adj.sum() > min(adj.shape):
                checked_conflicts += 1
    assert checked_conflicts > 100  # the random frames really contain competing pairs


def test_greedy_would_be_wrong_here_and_augmenting_path_is_not():
    # d0 can take g0 or g1, d1 only g0: greedy gives d0 -> g0 and leaves d1 out
    adj = np.array([[True, True], [True, False]])
    assert prefix_gains(adj).tolist() == [1, 1]
    # a longer chain: d0:{g0,g1} d1:{g1,g2} d2:{g0}  then d3:{g2}: sizes 1, 2, 3, 3
    adj = np.array([[1, 1, 0], [0, 1, 1], [1, 0, 0], [0, 0, 1]], dtype=bool)
    assert np.cumsum(prefix_gains(adj)).tolist() == [1, 2, 3, 3]
    assert max_matching_size(adj) == brute_max(adj) == 3


def test_empty_inputs():
    assert prefix_gains(np.zeros((0, 3), bool)).size == 0
    assert prefix_gains(np.zeros((3, 0), bool)).tolist() == [0, 0, 0]
    di, gi = assign(np.zeros((0, 2)), np.ones((2, 2)), 0.5)
    assert di.size == gi.size == 0


def test_assign_prefers_earlier_detections_then_least_distance():
    rng = np.random.default_rng(7)
    for _ in range(300):
        det, gt = random_frame(rng, 5, 4)
        radius = 0.8
        order = rng.permutation(len(det))
        di, gi = assign(det, gt, radius, order)
        dist = distances(det, gt)
        adj = dist <= radius
        assert len(set(di.tolist())) == len(di) and len(set(gi.tolist())) == len(gi)
        assert np.all(dist[di, gi] <= radius)
        assert len(di) == brute_max(adj)
        if len(det) == 0 or len(gt) == 0:
            continue
        # among all maximum matchings: the matched set that is best in `order`, then least distance
        rank = {int(d): k for k, d in enumerate(order)}
        cands = all_max_matchings(adj)
        def key(ch):
            ranks = sorted(rank[i] for i, j in enumerate(ch) if j >= 0)
            return ranks
        best_set = min(key(ch) for ch in cands)
        assert sorted(rank[int(d)] for d in di) == best_set
        best_dist = min(sum(dist[i, j] for i, j in enumerate(ch) if j >= 0)
                        for ch in cands if key(ch) == best_set)
        assert dist[di, gi].sum() == pytest.approx(best_dist, abs=1e-12)


def test_boundary_is_inclusive():
    di, _ = assign(np.array([[0.5, 0.0]]), np.array([[0.0, 0.0]]), 0.5)
    assert di.tolist() == [0]
    di, _ = assign(np.array([[0.5000001, 0.0]]), np.array([[0.0, 0.0]]), 0.5)
    assert di.size == 0
