"""Clusters: tracks that share detections, now (gated) or in their undecided past (last N-1 scans).

A cluster's global hypotheses are independent of every other cluster's, so each is solved alone.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components


def find_clusters(
    tid: np.ndarray, hist: np.ndarray, gate_leaf: np.ndarray, gate_det: np.ndarray, n_dets: int
) -> tuple[np.ndarray, np.ndarray, int]:
    """Connected components of the graph tree -- detection.

    Edges: a leaf of the tree gates the current detection, or used an old detection in
    hist[:, 1:] (decisions not yet fixed by N-scan pruning). Returns the cluster of each
    leaf (h,), of each current detection (n_dets,), and the number of clusters.
    """
    trees, leaf_tree = np.unique(tid, return_inverse=True)
    T = len(trees)
    old = hist[:, 1:]
    li, ci = np.nonzero(old >= 0)
    old_ids, old_node = np.unique(old[li, ci], return_inverse=True)
    n_nodes = T + n_dets + len(old_ids)
    rows = np.concatenate([leaf_tree[gate_leaf], leaf_tree[li]])
    cols = np.concatenate([T + gate_det, T + n_dets + old_node])
    g = coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_nodes, n_nodes))
    n, labels = connected_components(g, directed=False)
    return labels[leaf_tree], labels[T : T + n_dets], n


def prior_hypotheses(
    prev: list[list[tuple[float, np.ndarray]]],
    leaf_cluster: np.ndarray,
    value: np.ndarray,
    cap: int,
) -> dict[int, list[tuple[float, np.ndarray]]]:
    """Each new cluster's global hypotheses from the previous ones, best first.

    A previous cluster's hypotheses are projected onto the new clusters its trees fall in;
    where previous clusters merge, the projections are combined (cross product) and the
    `cap` best kept. A hypothesis' score is the sum of its leaves' values (`scoring.value`).
    """
    parts: dict[int, list[dict[tuple, float]]] = defaultdict(list)
    for hyps in prev:
        if len(hyps) == 1 and len(hyps[0][1]) == 1:  # the common case: one track, one hypothesis
            r = int(hyps[0][1][0])
            parts[int(leaf_cluster[r])].append({(r,): float(value[r])})
            continue
        members = np.unique(np.concatenate([r for _, r in hyps])) if hyps else np.zeros(0, dtype=np.int64)
        if len(members) == 0:
            continue
        labels = np.unique(leaf_cluster[members])
        proj: dict[int, dict[tuple, float]] = {int(c): {} for c in labels}
        for _, rows in hyps:
            labs = leaf_cluster[rows]
            for c in labels:
                sub = rows[labs == c]
                proj[int(c)][tuple(sub.tolist())] = float(value[sub].sum())
        for c, d in proj.items():
            parts[c].append(d)
    out: dict[int, list[tuple[float, np.ndarray]]] = {}
    for c, dicts in parts.items():
        combos: list[tuple[float, tuple]] = [(0.0, ())]
        for d in dicts:
            best = sorted(d.items(), key=lambda kv: -kv[1])[:cap]
            combos = [(s0 + s1, r0 + r1) for s0, r0 in combos for r1, s1 in best]
            combos.sort(key=lambda sr: -sr[0])
            del combos[cap:]
        out[c] = [(s, np.array(r, dtype=np.int64)) for s, r in combos]
    return out
