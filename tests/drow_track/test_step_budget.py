"""Bounded work per step: gating cap, GNN for oversized clusters, tracking in dense clutter (issue 12, item 3)."""

from collections import Counter

import numpy as np
import pytest

from drow_track.association import _children_of
from drow_track.config import AssociationConfig, TrackerConfig, config_from_mapping
from drow_track.gating import DENSE_PAIRS, gate, gate_mask
from evaluation.scenarios import scenario
from drow_track.scoring import birth_score, value
from drow_track.tracker import Tracker, _nearest_only
from drow_track.types import Detection

PERIOD = 1.0 / 13.0


def clutter_blob(rng: np.random.Generator, n: int, centre=(2.0, 0.0), half: float = 0.5) -> list[Detection]:
    xy = rng.uniform(-half, half, (n, 2)) + np.asarray(centre)
    return [Detection(float(x), float(y), 0.5, {"person": 0.5}) for x, y in xy]


def test_gate_mask_equals_dense_gate_on_both_paths():
    rng = np.random.default_rng(0)
    for h, m in ((30, 40), (400, 200)):  # the second is past DENSE_PAIRS: the k-d tree path
        x = np.concatenate([rng.uniform(0, 4, (h, 2)), rng.normal(0, 1, (h, 2))], axis=1)
        A = rng.normal(0, 0.2, (h, 2, 2))
        S = A @ np.swapaxes(A, 1, 2) + 0.01 * np.eye(2)
        z = rng.uniform(0, 4, (m, 2))
        want, _ = gate(x, S, z, 9.21, 0.7)
        assert np.array_equal(gate_mask(x, S, z, 9.21, 0.7), want) and want.any()
    assert 400 * 200 > DENSE_PAIRS


def test_nearest_only_keeps_the_nearest_gated():
    rng = np.random.default_rng(1)
    xy, z = rng.uniform(0, 1, (50, 2)), rng.uniform(0, 1, (80, 2))
    mask = rng.random((50, 80)) < 0.5
    kept = _nearest_only(mask.copy(), xy, z, 5)
    assert not (kept & ~mask).any() and (kept.sum(1) == np.minimum(mask.sum(1), 5)).all()
    d = ((z[None] - xy[:, None]) ** 2).sum(-1)
    for r in range(50):
        if mask[r].sum() > 5:
            assert d[r, kept[r]].max() <= d[r, mask[r] & ~kept[r]].min()


def test_degraded_child_is_the_best_assignment():
    """The GNN path gives the score of Murty's first solution (k = 1) on random clusters."""
    rng = np.random.default_rng(2)
    cfg = AssociationConfig(k_best=1, max_hypotheses=1)
    L0 = birth_score(cfg)
    for _ in range(40):
        n, m = int(rng.integers(2, 9)), int(rng.integers(1, 9))
        score = rng.normal(3.0, 5.0, n)
        miss = np.full(n, np.log(1 - 0.9 * cfg.gate_prob))
        gain = np.where(rng.random((n, m)) < 0.5, rng.normal(3.0, 4.0, (n, m)), -np.inf)
        prior = [(float(value(score).sum()), np.arange(n))]
        dets = np.arange(m)
        (s_m, _, cols_m), = _children_of(prior, dets, gain, miss, score, L0, cfg)
        (s_g, _, cols_g), = _children_of(prior, dets, gain, miss, score, L0, cfg, degraded=True)
        assert s_g == pytest.approx(s_m, abs=1e-9)
        assert all(np.isfinite(gain[r, c]) for r, c in enumerate(cols_g) if c >= 0)
        taken = cols_g[cols_g >= 0]
        assert len(set(taken.tolist())) == len(taken)
        # the columns chosen score what the path says: sum of values, births for the rest
        hit = cols_g >= 0
        vals = value(np.where(hit, score + gain[np.arange(n), np.maximum(cols_g, 0)], score + miss))
        assert s_g == pytest.approx(vals.sum() + (m - hit.sum()) * max(L0, 0.0), abs=1e-9)


def test_oversized_cluster_takes_the_degraded_path_and_keeps_every_detection():
    rng = np.random.default_rng(3)
    tr = Tracker()
    cap = tr.config.association.max_cluster_detections
    for k in range(6):
        dets = clutter_blob(rng, 3 * cap)
        tr.step(k * PERIOD, dets)
        # every detection of the scan is used by a track hypothesis (a hit or a birth)
        gids = set(range(tr._next_gid - len(dets), tr._next_gid))
        assert gids <= set(tr.leaves.hist[:, -1].tolist())
    assert tr.degraded_clusters > 0


def test_small_scene_keeps_murty():
    sc = scenario("crossing", seed=0)
    tr = Tracker()
    for t, d in zip(sc.stamps, sc.scans):
        tr.step(t, d)
    assert tr.degraded_clusters == 0


def test_murty_budget_degrades_beyond_it():
    """With a budget of 2 tracks per step, a scene of several two-track clusters degrades some."""
    base = TrackerConfig().association.model_dump()
    cfg = config_from_mapping({"association": {**base, "max_murty_tracks": 2}})
    tr, ref = Tracker(cfg), Tracker()
    pairs = [(2.0 * i, 0.0) for i in range(5)]
    for k in range(8):
        dets = [Detection(x + dx, y, 0.9) for x, y in pairs for dx in (0.0, 0.3)]
        tr.step(k * PERIOD, dets)
        ref.step(k * PERIOD, dets)
    assert tr.degraded_clusters > 0 and ref.degraded_clusters == 0


def lanes_scene(seed: int, n_clutter: int = 150, scans: int = 65, half: float = 5.0):
    """Five walkers on straight lanes 1.5 m apart (alternate directions, noise 5 cm, P_D 0.95)
    and `n_clutter` uniform false alarms per scan in the 2 half x 2 half square around them."""
    rng = np.random.default_rng(seed)
    t = np.arange(scans) * PERIOD
    sign = np.array([1.0, -1.0, 1.0, -1.0, 1.0])
    speed = np.array([1.0, 0.9, 1.1, 1.0, 0.8])
    x = -sign[:, None] * speed[:, None] * t[-1] / 2 + sign[:, None] * speed[:, None] * t
    y = (np.arange(5)[:, None] - 2) * 1.5 + 0.05 * t
    truth = np.stack([x, y], axis=-1)  # (5, T, 2)
    out = []
    for k in range(scans):
        dets = [Detection(*map(float, truth[i, k] + rng.normal(0, 0.05, 2)), 0.9, {"person": 0.8})
                for i in range(5) if rng.random() < 0.95]
        dets += [Detection(float(a), float(b), float(rng.uniform(0.3, 0.9)), {"person": 0.3})
                 for a, b in rng.uniform(-half, half, (n_clutter, 2))]
        out.append([dets[i] for i in rng.permutation(len(dets))])
    return t, truth, out, n_clutter / (2 * half) ** 2


def test_five_walkers_tracked_through_dense_clutter():
    """150 false alarms per scan (1.5 per m^2, 75 x the default density; the tracker is told
    the density): oversized clusters take the degraded path, and each walker's nearest
    confirmed track keeps one id over most of the run (after 1.5 s to confirm)."""
    t, truth, scans, density = lanes_scene(seed=0)
    a = {**TrackerConfig().association.model_dump(), "clutter_density": density,
         "birth_density": density}
    tr = Tracker(config_from_mapping({"association": a}))
    nearest = np.full((5, len(t)), -1)
    for k, (stamp, dets) in enumerate(zip(t, scans)):
        out = tr.step(stamp, dets)
        pos = np.array([x.position for x in out]).reshape(-1, 2)
        for i in range(5):
            dist = np.linalg.norm(pos - truth[i, k], axis=1)
            if len(dist) and dist.min() < 0.3:
                nearest[i, k] = out[int(np.argmin(dist))].id
    assert tr.degraded_clusters > 0
    kept = []
    for i in range(5):
        run = nearest[i, 20:]
        the_id, n = Counter(run.tolist()).most_common(1)[0]
        kept.append(n / len(run) if the_id > 0 else 0.0)
    # Seeds 0-5 give means 0.79-0.99 and minima 0.38-1.0 (a walker may be lost once in this
    # clutter, with or without the size caps); a broken association keeps no id for long.
    assert np.mean(kept) > 0.75 and min(kept) > 0.3, kept
    assert sum(f >= 0.8 for f in kept) >= 3, kept
