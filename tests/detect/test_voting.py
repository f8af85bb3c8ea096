import math

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter, maximum_filter

from drow_detect.config import VotingConfig
from drow_detect.voting import blur_kernel, class_vote_weights, vote

CLASSES = ("wheelchair", "walker", "person")
CFG = VotingConfig()


def probs_of(p_bg, p_cls, n):
    row = np.array([p_bg, *p_cls], dtype=float)
    return np.tile(row / row.sum(), (n, 1))


def test_two_clusters_two_detections_right_cells_and_classes():
    rng = np.random.default_rng(0)
    a = np.array([2.05, 1.05]) + rng.normal(0, 0.02, (20, 2))      # wheelchair, cell (20, 10)
    b = np.array([-0.95, 3.05]) + rng.normal(0, 0.02, (12, 2))     # walker, cell (-10, 30)
    c = np.array([5.05, -4.95]) + np.zeros((30, 2))                # below T: never votes
    xy = np.concatenate([a, b, c])
    probs = np.concatenate([probs_of(0.1, (0.8, 0.05, 0.05), 20),
                            probs_of(0.2, (0.1, 0.65, 0.05), 12),
                            probs_of(0.51, (0.2, 0.2, 0.09), 30)])
    det = vote(xy, probs, CLASSES, CFG)
    assert len(det.score) == 2
    np.testing.assert_allclose(det.xy, [[2.05, 1.05], [-0.95, 3.05]], atol=1e-9)
    assert [CLASSES[k] for k in det.label] == ["wheelchair", "walker"]
    assert det.score[0] > det.score[1] > 0          # more votes, higher score
    assert np.all(det.score < 1)
    np.testing.assert_allclose(det.probs.sum(axis=1), 1.0)


def test_per_class_centres_that_coincide_vote_as_one_shared_centre():
    rng = np.random.default_rng(3)
    xy = np.concatenate([np.array([2.0, 1.0]) + rng.normal(0, 0.1, (15, 2)),
                         np.array([-1.0, 2.5]) + rng.normal(0, 0.1, (9, 2))])
    probs = rng.dirichlet(np.ones(4), len(xy))
    probs[:, 0] *= 0.3
    probs /= probs.sum(axis=1, keepdims=True)
    cfg = VotingConfig(threshold=0.3)
    shared = vote(xy, probs, CLASSES, cfg)
    split = vote(np.repeat(xy[:, None], 3, axis=1), probs, CLASSES, cfg)
    assert len(shared.score) >= 2
    np.testing.assert_allclose(split.xy, shared.xy, atol=1e-12)
    np.testing.assert_allclose(split.score, shared.score, atol=1e-12)
    np.testing.assert_allclose(split.probs, shared.probs, atol=1e-12)


def test_per_class_centres_put_each_class_where_its_offsets_point():
    # walker-user's legs: unsure walker / person; as a walker they point 0.6 m ahead (to the
    # walker's frame), as a person at the legs. Shared offsets would land in between.
    n = 20
    probs = probs_of(0.05, (0.0, 0.5, 0.45), n)
    legs = np.array([3.0, 0.0]) + np.random.default_rng(1).normal(0, 0.02, (n, 2))
    xy = np.zeros((n, 3, 2))
    xy[:, 0] = legs                                  # wheelchair: p = 0, never counts
    xy[:, 1] = legs + [0.6, 0.0]
    xy[:, 2] = legs
    det = vote(xy, probs, CLASSES, VotingConfig(threshold=0.5, blur_sigma=1.5))
    assert len(det.score) == 2
    by_class = {CLASSES[k]: p for k, p in zip(det.label, det.xy)}
    np.testing.assert_allclose(by_class["walker"], [3.65, 0.05], atol=0.11)   # cell centres
    np.testing.assert_allclose(by_class["person"], [3.05, 0.05], atol=0.11)
    assert det.probs[:, 0].max() == 0.0


def test_no_votes_below_threshold():
    xy = np.array([[1.0, 1.0]] * 10)
    det = vote(xy, probs_of(0.6, (0.3, 0.05, 0.05), 10), CLASSES, VotingConfig(threshold=0.4))
    assert det.xy.shape == (0, 2) and det.probs.shape == (0, 3)
    det = vote(xy, probs_of(0.6, (0.3, 0.05, 0.05), 10), CLASSES, VotingConfig(threshold=0.3))
    assert len(det.score) == 1


def test_lone_vote_score_and_kernel_match_scipy():
    k = blur_kernel(CFG)
    impulse = np.zeros(61)
    impulse[30] = 1.0
    from scipy.ndimage import gaussian_filter1d
    np.testing.assert_allclose(gaussian_filter1d(impulse, CFG.blur_sigma, mode="constant")
                               [30 - len(k) // 2: 30 + len(k) // 2 + 1], k, atol=1e-15)
    det = vote(np.array([[0.33, -0.77]]), probs_of(0.2, (0.1, 0.6, 0.1), 1), CLASSES, CFG)
    assert det.score[0] == pytest.approx(1 - math.exp(-0.8 / CFG.score_scale))
    np.testing.assert_allclose(det.xy, [[0.35, -0.75]])


def test_class_weights_renormalised():
    p = np.array([[0.2, 0.5, 0.2, 0.1]])
    q = class_vote_weights(p, CLASSES, CFG)
    w = np.array([0.38, 0.60, 0.49, 0.49])
    np.testing.assert_allclose(q, (w * p)[:, 1:] / (w * p).sum())


def reference_vote(xy, probs, cfg):
    """Whole-area grids blurred in full with scipy: what `vote` must equal."""
    p_obj = 1 - probs[:, 0]
    m = p_obj > cfg.threshold
    xy, probs, p_obj = xy[m], probs[m], p_obj[m]
    q = class_vote_weights(probs, CLASSES, cfg)
    cells = np.floor(xy / cfg.cell_size).astype(int)
    lo = cells.min(0) - 40
    shape = tuple(cells.max(0) - lo + 41)
    agn = np.zeros(shape)
    cls = np.zeros((3,) + shape)
    for (i, j), po, qq in zip(cells - lo, p_obj, q):
        agn[i, j] += po
        cls[:, i, j] += qq
    b = gaussian_filter(agn, cfg.blur_sigma, mode="constant")
    bc = np.stack([gaussian_filter(g, cfg.blur_sigma, mode="constant") for g in cls])
    unit = blur_kernel(cfg)[len(blur_kernel(cfg)) // 2] ** 2
    peaks = (b == maximum_filter(b, size=cfg.nms_size, mode="constant")) & (b >= cfg.min_peak * unit)
    pi, pj = np.nonzero(peaks)
    v = b[pi, pj] / unit
    pc = bc[:, pi, pj].T
    at = np.stack([pi, pj], 1) + 0.5
    if cfg.refine_peaks:  # the vertex of a parabola fitted (np.polyfit) to the log values
        for k, (i, j) in enumerate(zip(pi, pj)):
            for axis, nb in ((0, [b[i - 1, j], b[i, j], b[i + 1, j]]),
                             (1, [b[i, j - 1], b[i, j], b[i, j + 1]])):
                a2, a1, _ = np.polyfit([-1.0, 0.0, 1.0], np.log(nb), 2)
                at[k, axis] += np.clip(-a1 / (2 * a2), -0.5, 0.5) if a2 < 0 else 0.0
    out_xy = (at + lo) * cfg.cell_size
    order = np.argsort(-v)
    return out_xy[order], v[order], (pc / pc.sum(1, keepdims=True))[order]


@pytest.mark.parametrize("refine", [True, False])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_equals_full_grid_reference(seed, refine):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-12, 12, (6, 2))
    centres[1] = centres[0] + [0.5, 0.2]          # two objects close enough to share a grid
    xy = np.concatenate([c + rng.normal(0, 0.15, (25, 2)) for c in centres])
    logits = rng.normal(0, 2, (len(xy), 4))
    probs = np.exp(logits) / np.exp(logits).sum(1, keepdims=True)
    cfg = VotingConfig(threshold=0.3, refine_peaks=refine)
    det = vote(xy, probs, CLASSES, cfg)
    rxy, rv, rp = reference_vote(xy, probs, cfg)
    assert len(det.score) == len(rv) >= 4
    np.testing.assert_allclose(det.xy, rxy, atol=1e-9)
    np.testing.assert_allclose(det.score, 1 - np.exp(-rv / cfg.score_scale), rtol=1e-9)
    np.testing.assert_allclose(det.probs, rp, atol=1e-12)


def test_score_monotone_in_evidence():
    base = np.array([[1.0, 1.0]])
    scores = [vote(np.repeat(base, n, 0), probs_of(0.3, (0.5, 0.1, 0.1), n), CLASSES, CFG).score[0]
              for n in (1, 3, 10, 30)]
    assert scores == sorted(scores) and len(set(scores)) == 4


def test_twice_the_beams_at_half_the_increment_give_the_same_detection():
    import math

    from drow_detect.voting import vote_weight
    rng = np.random.default_rng(3)
    xy = rng.normal([2.0, 1.0], 0.05, (12, 2))
    probs = probs_of(0.2, (0.1, 0.1, 0.6), 12)
    cfg = VotingConfig()
    coarse = vote(xy, probs, CLASSES, cfg, vote_weight(math.radians(0.5), cfg))
    fine = vote(np.repeat(xy, 2, axis=0), np.repeat(probs, 2, axis=0), CLASSES, cfg,
                vote_weight(math.radians(0.25), cfg))
    assert vote_weight(math.radians(0.25), cfg) == 0.5
    np.testing.assert_allclose(fine.score, coarse.score)
    np.testing.assert_allclose(fine.xy, coarse.xy)
    # the paper's unweighted votes: twice the beams, a higher score
    raw = VotingConfig(reference_increment_deg=0.0)
    assert vote_weight(math.radians(0.25), raw) == 1.0
    assert vote(np.repeat(xy, 2, axis=0), np.repeat(probs, 2, axis=0), CLASSES, raw).score[0] > \
        coarse.score[0]
