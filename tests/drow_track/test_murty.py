import itertools

import numpy as np
import pytest

from drow_track.murty import k_best


def brute_force(C):
    n, m = C.shape
    sols = []
    if n <= m:
        for cols in itertools.permutations(range(m), n):
            cost = sum(C[i, c] for i, c in enumerate(cols))
            if np.isfinite(cost):
                sols.append((cost, list(cols)))
    else:
        for rows in itertools.permutations(range(n), m):
            cost = sum(C[r, j] for j, r in enumerate(rows))
            if np.isfinite(cost):
                cols = [-1] * n
                for j, r in enumerate(rows):
                    cols[r] = j
                sols.append((cost, cols))
    return sorted(sols, key=lambda s: s[0])


@pytest.mark.parametrize("shape", [(3, 3), (2, 4), (4, 2), (3, 5), (1, 4), (4, 4)])
def test_k_best_equals_brute_force_in_order(shape):
    rng = np.random.default_rng(sum(shape))
    for trial in range(6):
        C = rng.uniform(0, 10, shape)
        C[rng.random(shape) < 0.25] = np.inf  # forbidden pairs
        expected = brute_force(C)
        got = k_best(C, 8)
        assert len(got) == min(8, len(expected))
        for (gc, gcols), (ec, ecols) in zip(got, expected):
            assert gc == pytest.approx(ec)
            assert list(gcols) == ecols
        costs = [c for c, _ in got]
        assert costs == sorted(costs)


def test_infeasible_matrix_yields_nothing():
    C = np.array([[np.inf, np.inf], [1.0, 2.0]])
    assert k_best(C, 3) == []


def test_all_solutions_enumerated_when_k_large():
    C = np.arange(9, dtype=float).reshape(3, 3) ** 1.5
    assert len(k_best(C, 100)) == 6


def test_nan_rejected():
    with pytest.raises(ValueError):
        k_best(np.array([[np.nan]]), 1)
