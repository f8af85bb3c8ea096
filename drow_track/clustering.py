"""Clusters: tracks that share detections, now (gated) or in their undecided past (last N-1 scans).

A cluster's global hypotheses are independent of every other cluster's, so each is solved alone.
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from .pruning import Cluster, Hyps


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
    n, labels = components(rows, cols, n_nodes)
    return labels[leaf_tree], labels[T : T + n_dets], n


def components(a: np.ndarray, b: np.ndarray, n_nodes: int) -> tuple[int, np.ndarray]:
    """Connected components of the undirected graph with edges a[i] -- b[i].

    Min-label propagation with pointer jumping (the graphs are small and shallow); components
    are numbered in the order of their lowest node, as `scipy.sparse.csgraph` numbers them.
    """
    label = np.arange(n_nodes)
    while len(a):
        low = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    roots, labels = np.unique(label, return_inverse=True)
    return len(roots), labels


def prior_hypotheses(
    prev: Hyps,
    leaf_cluster: np.ndarray,
    n_clusters: int,
    value: np.ndarray,
    cap: int,
    narrow: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[int, Cluster]]:
    """Each new cluster's global hypotheses from the previous ones, best first.

    A previous cluster's hypotheses are projected onto the new clusters its trees fall in;
    where previous clusters merge, the projections are combined (cross product) and the
    `cap` best kept. A hypothesis' score is the sum of its leaves' values (`scoring.value`).
    Returns the solo rows still alone in their new cluster (its only hypothesis, unchanged)
    and the hypotheses of every other cluster that has leaves. A cluster marked in `narrow`
    (n_clusters,) keeps only its best combination (the GNN clusters: one parent suffices).
    """
    solo_cl = leaf_cluster[prev.solo]
    parts_per_cluster = np.bincount(solo_cl, minlength=n_clusters)
    lc, vl = leaf_cluster.tolist(), value.tolist()  # the clusters are small: plain Python
    projected: list[dict[int, dict[tuple, float]]] = []
    for hyps in prev.multi:
        row_lists = [rows.tolist() for _, rows in hyps]
        labels = sorted({lc[r] for rows in row_lists for r in rows})
        if not labels:
            continue
        proj: dict[int, dict[tuple, float]] = {c: {} for c in labels}
        for rows in row_lists:
            for c in labels:
                sub = tuple(r for r in rows if lc[r] == c)
                proj[c][sub] = sum(vl[r] for r in sub)
        parts_per_cluster[labels] += 1
        projected.append(proj)
    alone = parts_per_cluster[solo_cl] == 1
    parts: dict[int, list[dict[tuple, float]]] = defaultdict(list)
    for r in prev.solo[~alone].tolist():
        parts[lc[r]].append({(r,): vl[r]})
    for proj in projected:
        for c, d in proj.items():
            parts[c].append(d)
    out: dict[int, Cluster] = {}
    for c, dicts in parts.items():
        if narrow is not None and narrow[c]:  # the best of each part: no cross product
            tops = [max(d.items(), key=lambda kv: kv[1]) for d in dicts]
            rows = [r for sub, _ in tops for r in sub]
            out[c] = [(sum(s for _, s in tops), np.array(rows, dtype=np.int64))]
            continue
        combos: list[tuple[float, tuple]] = [(0.0, ())]
        for d in dicts:
            best = sorted(d.items(), key=lambda kv: -kv[1])[:cap]
            combos = [(s0 + s1, r0 + r1) for s0, r0 in combos for r1, s1 in best]
            combos.sort(key=lambda sr: -sr[0])
            del combos[cap:]
        out[c] = [(s, np.array(r, dtype=np.int64)) for s, r in combos]
    return prev.solo[alone], out
