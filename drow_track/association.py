"""Data association: the k best joint assignments of each cluster's hypotheses (Murty).

A global hypothesis scores sum_r v(L_r) with v(L) = max(L, 0) (see `scoring.value`). For a parent
with leaves r_1..r_n (scores s_i) and the cluster's detections d_1..d_m the cost matrix is
n x (m + n): C[i, j] = -(v(s_i + Delta L_hit(r_i, d_j)) - v(s_i) - v(L_0)) where gated (else +inf),
C[i, m + i] = -(v(s_i + Delta L_miss(r_i)) - v(s_i)); a detection left unassigned starts a new
track with score L_0. A child's score is the parent's plus m v(L_0) minus the assignment cost. Children of all parents
are merged lazily in score order; at most k per parent, `max_hypotheses` per cluster, and none
more than `prune_log_ratio` below the best.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass

import numpy as np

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
) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(score, rows, column per row) of the best children of one cluster."""
    m = len(dets)
    v0 = max(L0, 0.0)
    if m == 0:  # nothing to assign: every leaf misses, hypotheses carry over
        return [
            (float(value(score[r] + miss[r]).sum()), r, np.full(len(r), -1)) for _, r in prior
        ]

    def gen(idx: int, s: float, rows: np.ndarray):
        n = len(rows)
        C = np.full((n, m + n), np.inf)
        if n:
            sr = score[rows]
            vr = value(sr)
            g = gain[np.ix_(rows, dets)]
            with np.errstate(invalid="ignore"):
                C[:, :m] = np.where(np.isfinite(g), vr[:, None] + v0 - value(sr[:, None] + g), np.inf)
            C[np.arange(n), m + np.arange(n)] = vr - value(sr + miss[rows])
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


def assign(
    priors: dict[int, list[tuple[float, np.ndarray]]],
    det_cluster: np.ndarray,
    n_clusters: int,
    gain: np.ndarray,
    miss: np.ndarray,
    score: np.ndarray,
    L0: float,
    cfg: AssociationConfig,
) -> Children:
    """Children hypotheses of every cluster; identical (leaf, detection) children are built once."""
    order = np.argsort(det_cluster, kind="stable")
    bounds = np.searchsorted(det_cluster[order], np.arange(n_clusters + 1))
    ch = Children([], [], [], [])
    leaf_ids: dict[tuple[int, int], int] = {}
    empty = [(0.0, np.zeros(0, dtype=np.int64))]
    quiet: list[tuple[int, np.ndarray]] = []  # one hypothesis, no detection: every leaf misses
    for c in range(n_clusters):
        dets = order[bounds[c] : bounds[c + 1]]
        prior = priors.get(c, empty)
        if len(dets) == 0 and len(prior) == 1:
            quiet.append((c, prior[0][1]))
            ch.hyps.append([])
            continue
        if c not in priors:  # detections no track gates: each starts a track
            first = len(ch.birth_det)
            ch.birth_det.extend(dets.tolist())
            ch.hyps.append([(len(dets) * max(L0, 0.0), [], list(range(first, first + len(dets))))])
            continue
        birth_ids: dict[int, int] = {}
        hyps = []
        for hscore, rows, cols in _children_of(prior, dets, gain, miss, score, L0, cfg):
            m = len(dets)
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
        rows = np.concatenate([r for _, r in quiet])
        first = len(ch.parent)
        ch.parent.extend(rows.tolist())
        ch.det.extend([-1] * len(rows))
        vals = value(score[rows] + miss[rows])
        start = 0
        for c, r in quiet:
            end = start + len(r)
            ch.hyps[c] = [(float(vals[start:end].sum()), list(range(first + start, first + end)), [])]
            start = end
    return ch
