"""Hypothesis pruning: N-scan pruning, removal of deleted leaves, garbage collection.

Global hypotheses are kept per cluster as lists of (score, leaf rows), best first.
"""

from __future__ import annotations

import numpy as np

from .hypotheses import NOT_BORN, Leaves
from .scoring import value

Hyps = list[list[tuple[float, np.ndarray]]]


def n_scan_prune(leaves: Leaves, hyps: Hyps) -> Hyps:
    """Fix the decisions of N scans ago (hist[:, 0]) to those of each cluster's best hypothesis.

    A tree in the best hypothesis keeps only leaves that made the same decision; a tree absent
    from it that already existed N scans ago is dropped; hypotheses using a dropped leaf go.
    """
    if len(leaves) == 0:
        return hyps
    trees, tree = np.unique(leaves.tid, return_inverse=True)
    h0 = leaves.hist[:, 0]
    absent = np.iinfo(np.int64).min
    req = np.full(len(trees), absent, dtype=np.int64)
    best = [c[0][1] for c in hyps if c and len(c[0][1])]
    if best:
        b = np.concatenate(best)
        req[tree[b]] = h0[b]
    r = req[tree]
    keep = np.where(r == absent, h0 == NOT_BORN, h0 == r)
    if keep.all():
        return hyps
    return [[(s, rows) for s, rows in c if keep[rows].all()] for c in hyps]


def drop_leaves(leaves: Leaves, hyps: Hyps, dead: np.ndarray) -> Hyps:
    """Remove dead leaves from every hypothesis (their tracks end there), re-score, dedupe, sort."""
    if not dead.any():
        return hyps
    out: Hyps = []
    v = value(leaves.score)
    for c in hyps:
        if len(c) == 1:  # the common case, no re-ranking needed
            rows = c[0][1]
            d = dead[rows]
            out.append(c if not d.any() else [(float(v[rows[~d]].sum()), rows[~d])])
            continue
        seen: dict[tuple, float] = {}
        for _, rows in c:
            kept = rows[~dead[rows]]
            seen.setdefault(tuple(kept.tolist()), float(v[kept].sum()))
        ranked = sorted(seen.items(), key=lambda kv: -kv[1])
        out.append([(s, np.array(r, dtype=np.int64)) for r, s in ranked])
    return out


def collect(leaves: Leaves, hyps: Hyps) -> tuple[Leaves, Hyps]:
    """Keep only leaves some hypothesis uses, renumbered; drop clusters with no track left."""
    used = np.zeros(len(leaves), dtype=bool)
    for c in hyps:
        for _, rows in c:
            used[rows] = True
    new_index = np.cumsum(used) - 1
    hyps = [[(s, new_index[rows]) for s, rows in c] for c in hyps if any(len(r) for _, r in c)]
    return leaves.take(np.nonzero(used)[0]), hyps
