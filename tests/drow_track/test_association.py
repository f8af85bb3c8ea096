import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from drow_track.association import assign, assign_solo
from drow_track.clustering import components
from drow_track.config import AssociationConfig
from drow_track.scoring import birth_score, value


def _canonical(parent, det, birth_det, hyps):
    """Per cluster: its hypotheses as (score, (parent, det) pairs, birth dets), best first.

    A cluster of one hypothesis with one track and no birth (a solo) carries no score.
    """
    out = []
    for c in hyps:
        rows = [[(parent[k], det[k]) for k in kids] + [("birth", birth_det[b]) for b in born]
                for _, kids, born in c]
        scores = None if len(rows) == 1 and len(rows[0]) == 1 and rows[0][0][0] != "birth" else [
            round(float(s), 12) for s, _, _ in c]
        out.append((rows, scores))
    return sorted(out, key=repr)


@pytest.mark.parametrize("k_best, max_hyps", [(4, 8), (1, 1), (2, 1)])
def test_assign_solo_matches_general_path(k_best, max_hyps):
    """The array path for one track and <= 1 detection gives what Murty's path gives."""
    rng = np.random.default_rng(k_best)
    cfg = AssociationConfig(k_best=k_best, max_hypotheses=max_hyps)
    n = 300
    score = rng.normal(0.0, 6.0, n)
    score[:20] = -1.0  # all-zero values: ties
    miss = np.log(1.0 - rng.choice([0.9, 0.05], n) * cfg.gate_prob)
    hit = rng.random(n) < 0.7  # leaf i gates one detection of its own
    m = int(hit.sum())
    det = np.full(n, -1)
    det[hit] = np.arange(m)
    gain = np.full((n, m), -np.inf)
    gain[hit, det[hit]] = rng.normal(4.0, 4.0, m)
    L0 = birth_score(cfg)
    fast = assign_solo(np.arange(n), det, gain, miss, score, L0, cfg)
    got = _canonical(fast.parent.tolist(), fast.det.tolist(), fast.birth_det.tolist(),
                     [[(0.0, [k], [])] for k in fast.solo.tolist()] + fast.hyps)
    v = value(score)
    priors = {i: [(float(v[i]), np.array([i]))] for i in range(n)}
    ch = assign(priors, np.nonzero(hit)[0], n, gain, miss, score, L0, cfg)
    assert got == _canonical(ch.parent, ch.det, ch.birth_det, ch.hyps)
    assert len(fast.hyps) > 0 and len(fast.solo) > 0


def test_components_match_scipy():
    rng = np.random.default_rng(0)
    for _ in range(50):
        n = int(rng.integers(1, 60))
        e = int(rng.integers(0, 2 * n))
        a, b = rng.integers(0, n, e), rng.integers(0, n, e)
        got_n, got = components(a, b, n)
        g = coo_matrix((np.ones(e), (a, b)), shape=(n, n))
        want_n, want = connected_components(g, directed=False)
        assert got_n == want_n and got.tolist() == want.tolist()
