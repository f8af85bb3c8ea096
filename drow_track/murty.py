"""Murty's k-best assignments over `scipy.optimize.linear_sum_assignment`.

`murty(C)` yields assignments of a cost matrix C (n, m) in non-decreasing total cost; entries
of +inf are forbidden pairs. With n <= m every row is assigned; with n > m every column is
(rows left over get -1). The generator is lazy: the next solution is computed only when asked.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Iterator

import numpy as np
from scipy.optimize import linear_sum_assignment


def _solve(C: np.ndarray) -> tuple[float, np.ndarray] | None:
    """Optimal assignment of every row of C (n <= m); None when infeasible."""
    try:
        rows, cols = linear_sum_assignment(C)
    except ValueError:
        return None
    cost = C[rows, cols].sum()
    if not np.isfinite(cost):
        return None
    return float(cost), cols


def _murty_rows(C: np.ndarray) -> Iterator[tuple[float, np.ndarray]]:
    n = C.shape[0]
    first = _solve(C)
    if first is None:
        return
    tie = itertools.count()
    # Each node: (cost, tie, assignment, constrained cost matrix, number of rows already fixed).
    heap = [(first[0], next(tie), first[1], C, 0)]
    while heap:
        cost, _, cols, Cn, fixed = heapq.heappop(heap)
        yield cost, cols
        # Partition the node's solution space: child i keeps rows < i as in `cols`, forbids
        # (i, cols[i]) and leaves rows > i free.
        Cf = Cn.copy()
        for i in range(fixed, n):
            child = Cf.copy()
            child[i, cols[i]] = np.inf
            sol = _solve(child)
            if sol is not None:
                heapq.heappush(heap, (sol[0], next(tie), sol[1], child, i))
            # Fix row i to cols[i] for the following children.
            keep = Cf[i, cols[i]]
            Cf[i, :] = np.inf
            Cf[:, cols[i]] = np.inf
            Cf[i, cols[i]] = keep


def murty(C: np.ndarray) -> Iterator[tuple[float, np.ndarray]]:
    """Yield (total cost, column of each row, -1 if none) in non-decreasing cost order."""
    C = np.asarray(C, dtype=float)
    if C.ndim != 2:
        raise ValueError("cost matrix must be 2-D")
    if np.isnan(C).any() or (C == -np.inf).any():
        raise ValueError("cost matrix entries must be finite or +inf")
    n, m = C.shape
    if n == 0:
        yield 0.0, np.zeros(0, dtype=int)
        return
    if n <= m:
        yield from _murty_rows(C)
        return
    for cost, rows_of_col in _murty_rows(C.T):
        cols = np.full(n, -1, dtype=int)
        cols[rows_of_col] = np.arange(m)
        yield cost, cols


def k_best(C: np.ndarray, k: int) -> list[tuple[float, np.ndarray]]:
    """The k lowest-cost assignments of C, best first (fewer if fewer exist)."""
    return list(itertools.islice(murty(C), k))
