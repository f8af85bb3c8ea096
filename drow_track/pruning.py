"""Hypothesis pruning: N-scan pruning, removal of deleted leaves, garbage collection.

Global hypotheses are kept per cluster (`Hyps`): the common cluster, one hypothesis holding one
track, as a row in the array `solo`; every other cluster as a list of (score, leaf rows), best
first. A hypothesis' score is the sum of its leaves' values (`scoring.value`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .hypotheses import NOT_BORN, Leaves
from .scoring import value

Cluster = list[tuple[float, np.ndarray]]


@dataclass
class Hyps:
    """The global hypotheses of every cluster: single-track clusters as rows, the rest as lists."""

    solo: np.ndarray  # (s,) leaf rows, each the only track of its cluster's only hypothesis
    multi: list[Cluster]  # the other clusters: (score, leaf rows), best first

    @staticmethod
    def empty() -> "Hyps":
        """No clusters."""
        return Hyps(np.zeros(0, dtype=np.int64), [])

    def best_rows(self) -> np.ndarray:
        """The leaves of each cluster's best hypothesis (unsorted)."""
        rows = [self.solo] + [c[0][1] for c in self.multi if c]
        return np.concatenate(rows) if len(rows) > 1 else self.solo


def n_scan_prune(leaves: Leaves, hyps: Hyps) -> Hyps:
    """Fix the decisions of N scans ago (hist[:, 0]) to those of each cluster's best hypothesis.

    A tree in the best hypothesis keeps only leaves that made the same decision; a tree absent
    from it that already existed N scans ago is dropped; hypotheses using a dropped leaf go.
    A solo cluster's track is its best hypothesis' only tree, with one leaf: nothing to prune.
    """
    if not hyps.multi:
        return hyps
    rows = np.concatenate([r for c in hyps.multi for _, r in c])
    if len(rows) == 0:
        return hyps
    trees, tree = np.unique(leaves.tid[rows], return_inverse=True)
    h0 = leaves.hist[:, 0]
    absent = np.iinfo(np.int64).min
    req = np.full(len(trees), absent, dtype=np.int64)
    best = [c[0][1] for c in hyps.multi if c and len(c[0][1])]
    if best:
        b = np.concatenate(best)
        req[np.searchsorted(trees, leaves.tid[b])] = h0[b]
    r = req[tree]
    keep_rows = np.where(r == absent, h0[rows] == NOT_BORN, h0[rows] == r)
    if keep_rows.all():
        return hyps
    keep = np.ones(len(leaves), dtype=bool)
    keep[rows] = keep_rows
    return Hyps(hyps.solo, [[(s, rr) for s, rr in c if keep[rr].all()] for c in hyps.multi])


def drop_leaves(leaves: Leaves, hyps: Hyps, dead: np.ndarray) -> Hyps:
    """Remove dead leaves from every hypothesis (their tracks end there), re-score, dedupe, sort."""
    if not dead.any():
        return hyps
    out: list[Cluster] = []
    v = value(leaves.score)
    for c in hyps.multi:
        if len(c) == 1:  # no re-ranking needed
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
    return Hyps(hyps.solo[~dead[hyps.solo]], out)


def collect(leaves: Leaves, hyps: Hyps) -> tuple[Leaves, Hyps]:
    """Keep only leaves some hypothesis uses, renumbered; drop clusters with no track left.

    A cluster left with one hypothesis of one track becomes solo.
    """
    used = np.zeros(len(leaves), dtype=bool)
    used[hyps.solo] = True
    multi = [c for c in hyps.multi if any(len(r) for _, r in c)]
    for c in multi:
        for _, rows in c:
            used[rows] = True
    new_index = np.cumsum(used) - 1
    solo = [new_index[hyps.solo]]
    out: list[Cluster] = []
    for c in multi:
        if len(c) == 1 and len(c[0][1]) == 1:
            solo.append(new_index[c[0][1]])
        else:
            out.append([(s, new_index[rows]) for s, rows in c])
    solo_rows = np.concatenate(solo) if len(solo) > 1 else solo[0]
    return leaves.take(np.nonzero(used)[0]), Hyps(solo_rows.astype(np.int64), out)
