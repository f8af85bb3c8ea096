"""Data association: the k best joint assignments of each cluster's hypotheses (Murty).

A global hypothesis scores sum_r v(L_r) with v(L) = max(L, 0) (see `scoring.value`). For a parent
with leaves r_1..r_n (scores s_i) and the cluster's detections d_1..d_m the cost matrix is
n x (m + n): C[i, j] = -(v(s_i + Delta L_hit(r_i, d_j)) - v(s_i) - v(L_0)) where gated (else +inf),
C[i, m + i] = -(v(s_i + Delta L_miss(r_i)) - v(s_i)); a detection left unassigned starts a new
track with score L_0. A child's score is the parent's plus m v(L_0) minus the assignment cost. Children of all parents
are merged lazily in score order; at most k per parent, `max_hypotheses` per cluster, and none
more than `prune_log_ratio` below the best.

A cluster too large for Murty within a scan's time (`degraded`, see the size caps in
`AssociationConfig`) takes one child instead: the best assignment of its best parent (GNN,
one `linear_sum_assignment`). Its detections still all count: assigned, or each a new track.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from .config import AssociationConfig
from .murty import murty
from .scoring import value


@dataclass
class Children:
    """The new leaves to build and the global hypotheses over them, per cluster, best first."""

    parent: list[int]  # leaf children: predicted row ...
    det: list[int]  # ... and detection index (-1 miss)
    birth_det: list[int]  # births: detection index
    hyps: list[list[tuple[float, list[int], list[int]]]]  # (score, leaf-child ids, birth ids)


def _children_of(
    prior: list[tuple[float, np.ndarray]],
    dets: np.ndarray,
    gain: np.ndarray,
    miss: np.ndarray,
    score: np.ndarray,
    L0: float,
    cfg: AssociationConfig,
    degraded: bool = False,
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(score, rows, column per row, -1 a miss) of the best children of one cluster."""
    m = len(dets)
    v0 = max(L0, 0.0)
    if m == 0:  # nothing to assign: every leaf misses, hypotheses carry over
        return [
            (float(value(score[r] + miss[r]).sum()), r, np.full(len(r), -1)) for _, r in prior
        ]
    if degraded:
        return [_best_child(prior[0], dets, gain, miss, score, v0)]

    # the cost entries of every leaf of the cluster, computed once for all its parents
    members = np.array(sorted({r for _, rows in prior for r in rows.tolist()}), dtype=np.int64)
    sm = score[members]
    vm = value(sm)
    g = gain[np.ix_(members, dets)]
    hit_cost = np.where(np.isfinite(g), vm[:, None] + v0 - value(sm[:, None] + g), np.inf)
    miss_cost = vm - value(sm + miss[members])

    def gen(idx: int, s: float, rows: np.ndarray):
        n = len(rows)
        C = np.full((n, m + n), np.inf)
        if n:
            loc = np.searchsorted(members, rows)
            C[:, :m] = hit_cost[loc]
            C[np.arange(n), m + np.arange(n)] = miss_cost[loc]
        base = s + m * v0
        if n == 1:  # one row: the k best assignments are its k cheapest entries
            order = np.argsort(C[0], kind="stable")[: cfg.k_best]
            sols = ((C[0, j], np.array([j])) for j in order if np.isfinite(C[0, j]))
        else:
            sols = itertools.islice(murty(C), cfg.k_best)
        for cost, cols in sols:
            yield (cost - base, idx, rows, cols)

    if len(prior) == 1:
        streams = gen(0, *prior[0])
    else:
        streams = heapq.merge(*(gen(i, s, r) for i, (s, r) in enumerate(prior)), key=lambda t: t[0])
    out: list[tuple[float, np.ndarray, np.ndarray]] = []
    for neg, _, rows, cols in streams:
        if out and (-neg < out[0][0] - cfg.prune_log_ratio or len(out) >= cfg.max_hypotheses):
            break
        out.append((-neg, rows, cols))
    return out


def _best_child(
    prior: tuple[float, np.ndarray],
    dets: np.ndarray,
    gain: np.ndarray,
    miss: np.ndarray,
    score: np.ndarray,
    v0: float,
) -> tuple[float, np.ndarray, np.ndarray]:
    """The single best child of one parent hypothesis (GNN): one rectangular assignment.

    With every row's miss as the baseline, a hit costs C_hit - C_miss; only negative entries
    can improve on the misses, so the assignment runs over the rows and columns that have one,
    with 0 (read as a miss) elsewhere: a maximal matching of that matrix is optimal for the
    problem with miss columns, and much smaller than Murty's n x (m + n).
    """
    s, rows = prior
    m = len(dets)
    sr = score[rows]
    vr = value(sr)
    miss_cost = vr - value(sr + miss[rows])
    cols = np.full(len(rows), -1, dtype=np.int64)
    g = gain[np.ix_(rows, dets)]
    i, j = np.nonzero(g > -np.inf)
    rel = vr[i] + v0 - value(sr[i] + g[i, j]) - miss_cost[i]
    better = rel < 0.0
    i, j, rel = i[better], j[better], rel[better]
    cost = float(miss_cost.sum())
    if len(i):
        ri, i_loc = np.unique(i, return_inverse=True)
        cj, j_loc = np.unique(j, return_inverse=True)
        C = np.zeros((len(ri), len(cj)))
        C[i_loc, j_loc] = rel
        r, c = linear_sum_assignment(C)
        used = C[r, c] < 0.0
        cols[ri[r[used]]] = cj[c[used]]
        cost += float(C[r[used], c[used]].sum())
    return (s + m * v0 - cost, rows, cols)


def assign(
    priors: dict[int, list[tuple[float, np.ndarray]]],
    det_cluster: np.ndarray,
    n_clusters: int,
    gain: np.ndarray,
    miss: np.ndarray,
    score: np.ndarray,
    L0: float,
    cfg: AssociationConfig,
    degraded: np.ndarray | None = None,
) -> Children:
    """Children hypotheses of the clusters in `priors`; identical (leaf, detection) children are built once.

    `degraded` (n_clusters,) marks the clusters solved by one best assignment (GNN).
    """
    order = np.argsort(det_cluster, kind="stable")
    bounds = np.searchsorted(det_cluster[order], np.arange(n_clusters + 1))
    ch = Children([], [], [], [])
    leaf_ids: dict[tuple[int, int], int] = {}
    quiet: list[np.ndarray] = []  # one hypothesis, no detection: every leaf misses
    for c, prior in priors.items():
        dets = order[bounds[c] : bounds[c + 1]]
        if len(dets) == 0 and len(prior) == 1:
            quiet.append(prior[0][1])
            continue
        birth_ids: dict[int, int] = {}
        hyps = []
        m = len(dets)
        gnn = degraded is not None and bool(degraded[c])
        for hscore, rows, cols in _children_of(prior, dets, gain, miss, score, L0, cfg, gnn):
            kids = []
            taken = np.zeros(m, dtype=bool)
            for r, col in zip(rows.tolist(), cols.tolist()):
                d = int(dets[col]) if 0 <= col < m else -1
                if d >= 0:
                    taken[col] = True
                key = (r, d)
                if key not in leaf_ids:
                    leaf_ids[key] = len(ch.parent)
                    ch.parent.append(r)
                    ch.det.append(d)
                kids.append(leaf_ids[key])
            born = []
            for d in dets[~taken].tolist():
                if d not in birth_ids:
                    birth_ids[d] = len(ch.birth_det)
                    ch.birth_det.append(d)
                born.append(birth_ids[d])
            hyps.append((hscore, kids, born))
        ch.hyps.append(hyps)
    if quiet:  # batched: these leaves have a single child each, their miss
        rows = np.concatenate(quiet)
        first = len(ch.parent)
        ch.parent.extend(rows.tolist())
        ch.det.extend([-1] * len(rows))
        vals = value(score[rows] + miss[rows])
        start = 0
        for r in quiet:
            end = start + len(r)
            ch.hyps.append([(float(vals[start:end].sum()), list(range(first + start, first + end)), [])])
            start = end
    return ch


@dataclass
class SoloChildren:
    """Children of single-track clusters with at most one detection, as arrays."""

    parent: np.ndarray  # (c,) predicted row of each leaf child ...
    det: np.ndarray  # (c,) ... and its detection index (-1 miss)
    birth_det: np.ndarray  # (b,) births: detection index
    solo: np.ndarray  # leaf-child ids that are again their cluster's only hypothesis and track
    hyps: list[list[tuple[float, list[int], list[int]]]]  # the other clusters, as in Children


def assign_solo(
    rows: np.ndarray,
    det: np.ndarray,
    gain: np.ndarray,
    miss: np.ndarray,
    score: np.ndarray,
    L0: float,
    cfg: AssociationConfig,
) -> SoloChildren:
    """The k best children of clusters holding one leaf rows[i] and at most one detection det[i] (-1: none).

    Vectorised `_children_of` for that case: with no detection the leaf misses; with one, the
    children are the hit (score v(s + Delta L_hit)) and the miss with a birth (v(s + Delta L_miss)
    + v(L_0)), best first, the second kept when k, `max_hypotheses` and `prune_log_ratio` allow.
    """
    quiet = det < 0
    qr = rows[quiet]
    r, d = rows[~quiet], det[~quiet]
    n = len(r)
    v0 = max(L0, 0.0)
    sr = score[r]
    vr = value(sr)
    c_hit = vr + v0 - value(sr + gain[r, d])
    c_miss = vr - value(sr + miss[r])
    base = vr + v0
    hit_first = c_hit <= c_miss
    s1 = base - np.where(hit_first, c_hit, c_miss)
    s2 = base - np.where(hit_first, c_miss, c_hit)
    both = np.zeros(n, dtype=bool)
    if cfg.k_best >= 2 and cfg.max_hypotheses >= 2:
        both = ~(s2 < s1 - cfg.prune_log_ratio)
    has_hit = hit_first | both
    has_miss = ~hit_first | both
    hit_rows = np.nonzero(has_hit)[0]
    miss_rows = np.nonzero(has_miss)[0]
    nq, nh = len(qr), len(hit_rows)
    parent = np.concatenate([qr, r[hit_rows], r[miss_rows]])
    det_out = np.concatenate([np.full(nq, -1), d[hit_rows], np.full(len(miss_rows), -1)])
    hit_id = np.full(n, -1)
    hit_id[hit_rows] = nq + np.arange(nh)
    miss_id = np.full(n, -1)
    miss_id[miss_rows] = nq + nh + np.arange(len(miss_rows))
    birth_id = np.full(n, -1)
    birth_id[miss_rows] = np.arange(len(miss_rows))
    only_hit = hit_first & ~both
    solo = np.concatenate([np.arange(nq), hit_id[only_hit]])
    hyps = []
    for i in np.nonzero(~only_hit)[0].tolist():
        hit = (float(s1[i] if hit_first[i] else s2[i]), [int(hit_id[i])], [])
        mis = (float(s2[i] if hit_first[i] else s1[i]), [int(miss_id[i])], [int(birth_id[i])])
        if not both[i]:
            hyps.append([mis])
        else:
            hyps.append([hit, mis] if hit_first[i] else [mis, hit])
    return SoloChildren(parent.astype(np.int64), det_out.astype(np.int64),
                        d[miss_rows].astype(np.int64), solo.astype(np.int64), hyps)
