"""PR curves, AP, peak-F1 and EER: hand-worked examples, an independent trapezoid, brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from tests.evaluation.eval_builders import HAND_FRAMES, annotations, dets
from drow_detect.data.ground_truth import CLASSES
from evaluation.frames import DetArrays, EvalFrames
from evaluation.matching import distances
from evaluation.pr import (PRCurve, average_precision, equal_error_rate, match_frames, peak_f1,
                           pr_curve, summary)

RADII = (0.1, 0.3, 0.5, 0.7, 0.9)


def hand_curves(per_class="argmax"):
    frames = EvalFrames.build(CLASSES, HAND_FRAMES)
    return {name: mm.curve(0.5) for name, mm in match_frames(frames, RADII, per_class).items()}


def test_hand_example_agnostic():
    c = hand_curves()["agnostic"]
    # t = 0.9: {d1}: 1 TP; t = 0.8: + d2 (dup), d4: 2 TP; t = 0.7: + d5: 2 TP; t = 0.6: + d3: 3
    assert c.thresholds.tolist() == [0.9, 0.8, 0.7, 0.6]
    assert c.tp.tolist() == [1, 2, 2, 3]
    assert c.n_kept.tolist() == [1, 3, 4, 5]
    np.testing.assert_allclose(c.precision, [1, 2 / 3, 1 / 2, 3 / 5])
    np.testing.assert_allclose(c.recall, [1 / 3, 2 / 3, 2 / 3, 1])
    # AP: [0, 1/3] at 1, then trapezoids: 1/3 + 5/18 + 0 + 11/60 = 143/180
    assert average_precision(c) == pytest.approx(143 / 180, abs=1e-12)
    # F1: 1/2, 2/3, 4/7, 3/4; |P - R| least at the second point (0): EER 2/3 (every point has
    # TP > 0, so skipping TP = 0 points does not change it)
    assert peak_f1(c) == (pytest.approx(0.75), 3)
    assert equal_error_rate(c) == (pytest.approx(2 / 3), 1)
    s = summary(c)
    assert s["n_gt"] == 3 and s["n_det"] == 5 and s["threshold_at_peak_f1"] == 0.6
    assert s["max_recall"] == 1.0  # d3 at 0.6 reaches the third object


def test_hand_example_per_class():
    curves = hand_curves()
    w = curves["wheelchair"]
    # wheelchair scores: d1 0.9, d2 0.8, d4 0.8, d3 0.6 * 0.5 = 0.3; GT W1, W2
    np.testing.assert_allclose(w.thresholds, [0.9, 0.8, 0.3])
    assert w.tp.tolist() == [1, 2, 2]
    np.testing.assert_allclose(w.precision, [1, 2 / 3, 1 / 2])
    np.testing.assert_allclose(w.recall, [1 / 2, 1, 1])
    assert average_precision(w) == pytest.approx(11 / 12, abs=1e-12)
    assert peak_f1(w)[0] == pytest.approx(0.8)
    assert equal_error_rate(w)[0] == pytest.approx(5 / 6)
    # walker: only d5, in the empty frame: a false positive; the walker K1 is missed. Its one
    # point has P = R = 0 (no true positive), which is not an equal-error point: EER 0, no index
    k = curves["walker"]
    assert k.tp.tolist() == [0] and k.n_gt == 1 and k.n_det == 1
    assert average_precision(k) == 0.0 and peak_f1(k) == (0.0, None)
    assert equal_error_rate(k) == (0.0, None)
    assert summary(k)["threshold_at_peak_f1"] is None  # no threshold to report
    assert summary(k)["max_recall"] == 0.0  # the walker is never reached
    # person: annotated, never present, never detected: undefined, not zero
    p = summary(curves["person"])
    assert p["ap"] is None and p["peak_f1"] is None and p["eer"] is None and p["n_gt"] == 0


def test_hand_example_per_class_all_detections():
    # the DROW protocol: every detection is a candidate of every class it has a score for
    curves = hand_curves("all")
    assert curves["agnostic"].tp.tolist() == hand_curves()["agnostic"].tp.tolist()
    # wheelchair: d5 (a walker without probs) scores 0 for wheelchair and is no candidate, so
    # the curve equals the argmax one
    w = curves["wheelchair"]
    np.testing.assert_allclose(w.thresholds, [0.9, 0.8, 0.3])
    assert w.tp.tolist() == [1, 2, 2]
    # walker: d3 (argmax wheelchair, p(walker) = 0.5, score 0.3) now finds K1; d5 (0.7) is the FP
    k = curves["walker"]
    np.testing.assert_allclose(k.thresholds, [0.7, 0.3])
    assert k.tp.tolist() == [0, 1] and k.n_kept.tolist() == [1, 2] and k.n_gt == 1
    # AP: flat at P = 0 from recall 0 to the first point (R = 0), then the trapezoid from
    # (R 0, P 0) to (R 1, P 1/2): 1/4
    assert average_precision(k) == pytest.approx(0.25, abs=1e-12)
    assert peak_f1(k)[0] == pytest.approx(2 / 3)


def test_unknown_per_class_mode_is_refused():
    with pytest.raises(ValueError, match="per_class"):
        match_frames(EvalFrames.build(CLASSES, HAND_FRAMES), RADII, "top2")


def test_radius_changes_the_example():
    frames = EvalFrames.build(CLASSES, HAND_FRAMES)
    mm = match_frames(frames, RADII)["agnostic"]
    # at 0.1 m only d1 (0.1 from W1) and d3 (0.1 from K1) match; d4 is 0.2 from W2
    assert mm.curve(0.1).tp.tolist() == [1, 1, 1, 2]
    assert mm.curve(0.9).tp.tolist() == [1, 2, 2, 3]


def test_ties_within_a_frame_do_not_depend_on_order():
    # two detections with equal score near one centre, one near another; any order, same curve
    base = [(0.0, 0.0, 0.5, "person"), (0.1, 0.0, 0.5, "person"), (1.0, 0.0, 0.5, "person"),
            (1.05, 0.0, 0.4, "person")]
    ann = annotations(0, {"person": [(0.05, 0.0), (1.0, 0.0)]})
    results = set()
    for perm in ([0, 1, 2, 3], [3, 2, 1, 0], [1, 0, 3, 2], [2, 3, 0, 1]):
        fr = EvalFrames.build(CLASSES, [("x", ann, dets(*[base[i] for i in perm]))])
        c = match_frames(fr, (0.3,))["agnostic"].curve(0.3)
        results.add((tuple(c.thresholds), tuple(c.tp), tuple(c.n_kept)))
    assert results == {((0.5, 0.4), (2, 2), (3, 4))}


def test_all_tied_perfect_detector_has_ap_one():
    fr = EvalFrames.build(CLASSES, [("x", annotations(0, {"walker": [(1, 0), (3, 0)]}),
                                     dets((1, 0, 0.5, "walker"), (3, 0, 0.5, "walker")))])
    c = match_frames(fr, (0.5,))["agnostic"].curve(0.5)
    assert len(c) == 1 and average_precision(c) == 1.0 and peak_f1(c)[0] == 1.0


def test_no_detections_with_ground_truth_is_zero():
    fr = EvalFrames.build(CLASSES, [("x", annotations(0, {"walker": [(1, 0)]}), DetArrays.empty())])
    s = summary(match_frames(fr, (0.5,))["agnostic"].curve(0.5))
    assert (s["ap"], s["peak_f1"], s["eer"], s["n_gt"], s["n_det"]) == (0.0, 0.0, 0.0, 1, 0)
    assert s["max_recall"] == 0.0


def test_max_recall_is_the_share_any_detection_reaches():
    # three objects, one detection on each of two, a third detection far from everything:
    # kept at every threshold, the detections reach 2 of 3 whatever their order
    fr = EvalFrames.build(CLASSES, [("x", annotations(0, {"walker": [(1, 0), (3, 0), (5, 0)]}),
                                     dets((1, 0, 0.2, "walker"), (3.1, 0, 0.9, "walker"),
                                          (9, 9, 0.95, "walker")))])
    c = match_frames(fr, (0.5,))["agnostic"].curve(0.5)
    assert summary(c)["max_recall"] == pytest.approx(2 / 3)
    assert summary(PRCurve(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, int),
                           np.zeros(0, int), 0, 0))["max_recall"] is None  # no ground truth


def test_ap_equals_independent_trapezoid_on_random_curves():
    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 200))
        scores = np.round(rng.random(n), 2)  # many ties
        gains = (rng.random(n) < 0.6).astype(np.int8)
        n_gt = int(gains.sum() + rng.integers(0, 20)) or 1
        c = pr_curve(scores, gains, n_gt)
        # independent: numpy's trapezoid over the points, the curve extended to recall 0
        r = np.concatenate([[0.0], c.recall])
        p = np.concatenate([[c.precision[0]], c.precision])
        assert average_precision(c) == pytest.approx(np.trapezoid(p, r), abs=1e-12)
        # and from first principles: precision/recall recomputed at every distinct threshold
        loop_ap, prev_r, prev_p = 0.0, 0.0, None
        for t in sorted(set(scores.tolist()), reverse=True):
            kept = scores >= t
            tp = int(gains[kept].sum())
            pr, rc = tp / kept.sum(), tp / n_gt
            prev_p = pr if prev_p is None else prev_p
            loop_ap += (rc - prev_r) * (pr + prev_p) / 2
            prev_r, prev_p = rc, pr
        assert average_precision(c) == pytest.approx(loop_ap, abs=1e-12)


def test_peak_f1_and_eer_hand_case():
    c = PRCurve(np.array([0.9, 0.5, 0.2]), np.array([1.0, 0.8, 0.4]), np.array([0.2, 0.6, 0.9]),
                np.array([1, 3, 4]), np.array([1, 4, 10]), 5, 10)
    # F1: 2*.2/1.2 = 1/3, 2*.48/1.4 = 0.6857, 2*.36/1.3 = 0.5538; |P-R|: .8, .2, .5
    assert peak_f1(c) == (pytest.approx(0.96 / 1.4), 1)
    assert equal_error_rate(c) == (pytest.approx(0.7), 1)
    # AP: 0.2 * 1 + 0.4 * 0.9 + 0.3 * 0.6 = 0.74
    assert average_precision(c) == pytest.approx(0.74)


def test_eer_skips_the_degenerate_point_of_a_false_positive_on_top():
    # the top-scoring detection is a false positive: the first point is P = R = 0 (|P - R| = 0),
    # which must not win; P: 0, 1/2, 2/3, 3/4; R: 0, 1/3, 2/3, 1 -> they cross at 2/3
    c = pr_curve(np.array([0.9, 0.8, 0.7, 0.6]), np.array([0, 1, 1, 1]), 3)
    np.testing.assert_allclose(c.precision, [0, 1 / 2, 2 / 3, 3 / 4])
    np.testing.assert_allclose(c.recall, [0, 1 / 3, 2 / 3, 1])
    assert equal_error_rate(c) == (pytest.approx(2 / 3), 2)
    assert summary(c)["eer"] == pytest.approx(2 / 3)
    # peak-F1 is unaffected: F1 0, 0.4, 2/3, 6/7
    assert peak_f1(c) == (pytest.approx(6 / 7), 3)
    # several false positives on top, then a single true positive: the only valid point
    c = pr_curve(np.array([0.9, 0.8, 0.7]), np.array([0, 0, 1]), 2)
    assert equal_error_rate(c) == (pytest.approx((1 / 3 + 1 / 2) / 2), 2)
    # only false positives: no valid point, EER 0
    assert equal_error_rate(pr_curve(np.array([0.9, 0.5]), np.array([0, 0]), 4)) == (0.0, None)


def brute_force_eer_and_f1(scores: np.ndarray, gains: np.ndarray, n_gt: int):
    """EER and peak-F1 straight from the definitions, recomputing P and R at every threshold:
    EER = (P + R) / 2 where |P - R| is least over thresholds with TP > 0 (highest on a tie),
    0 if there is none; peak-F1 = max 2PR / (P + R) (0 where P + R = 0)."""
    best_gap, eer, f1 = None, 0.0, 0.0
    for t in sorted(set(scores.tolist()), reverse=True):
        kept = scores >= t
        tp = int(gains[kept].sum())
        p, r = tp / int(kept.sum()), tp / n_gt
        if p + r > 0:
            f1 = max(f1, 2 * p * r / (p + r))
        if tp == 0:
            continue
        if best_gap is None or abs(p - r) < best_gap:
            best_gap, eer = abs(p - r), (p + r) / 2
    return eer, f1


def test_eer_and_peak_f1_equal_brute_force_on_random_curves():
    rng = np.random.default_rng(5)
    n_fp_on_top = 0
    for _ in range(200):
        n = int(rng.integers(1, 60))
        scores = np.round(rng.random(n), 2)  # ties
        gains = (rng.random(n) < rng.uniform(0.05, 0.9)).astype(np.int8)
        n_gt = int(gains.sum() + rng.integers(0, 10)) or 1
        c = pr_curve(scores, gains, n_gt)
        n_fp_on_top += int(c.tp[0] == 0)
        eer, f1 = brute_force_eer_and_f1(scores, gains, n_gt)
        got_eer, k = equal_error_rate(c)
        assert got_eer == pytest.approx(eer, abs=1e-12)
        assert (k is None) == (not gains.any())
        if k is not None:
            assert c.tp[k] > 0
        assert peak_f1(c)[0] == pytest.approx(f1, abs=1e-12)
    assert n_fp_on_top > 20  # the case that used to give EER 0 is well represented


def reference_curve(frames: EvalFrames, name: str, radius: float, per_class: str):
    """Re-match every frame from scratch at every threshold with scipy's Hungarian method."""
    if name == "agnostic":
        d_keep, score, g_keep = np.ones(frames.det_score.size, bool), frames.det_score, None
    else:
        ci = frames.classes.index(name)
        score = frames.det_class_score[:, ci]
        d_keep = frames.det_cls == ci if per_class == "argmax" else score > 0
        g_keep = frames.gt_cls == ci
    g_keep = np.ones(frames.gt_cls.size, bool) if g_keep is None else g_keep
    df, gf = frames.det_frame, frames.gt_frame
    n_gt = int(g_keep.sum())
    points = []
    for t in sorted(set(score[d_keep].tolist()), reverse=True):
        tp = kept = 0
        for f in range(frames.n_frames):
            dm = d_keep & (df == f) & (score >= t)
            gm = g_keep & (gf == f)
            kept += int(dm.sum())
            if dm.any() and gm.any():
                dist = distances(frames.det_xy[dm], frames.gt_xy[gm])
                r, c = linear_sum_assignment(np.where(dist <= radius, 0.0, 1.0))
                tp += int((dist[r, c] <= radius).sum())
        points.append((t, tp, kept, tp / kept, tp / n_gt if n_gt else np.nan))
    return points


@pytest.mark.parametrize("per_class", ["all", "argmax"])
def test_curves_equal_rematching_every_threshold_on_random_data(per_class):
    rng = np.random.default_rng(11)
    items = []
    for i in range(60):
        k = int(rng.integers(0, 5))
        objs = {c: [tuple(p) for p in rng.uniform(0, 3, (k, 2))[rng.integers(0, 3, k) == ci]]
                for ci, c in enumerate(CLASSES)}
        ann = annotations(i, objs)
        m = int(rng.integers(0, 7))
        ds = []
        for _ in range(m):
            x, y = rng.uniform(0, 3, 2)
            p = rng.dirichlet([1, 1, 1])
            ds.append((x, y, round(float(rng.random()), 1), CLASSES[int(np.argmax(p))],
                       dict(zip(CLASSES, p))))
        items.append((f"f{i}", ann, dets(*ds)))
    frames = EvalFrames.build(CLASSES, items)
    mm = match_frames(frames, RADII, per_class)
    for name in ("agnostic", *CLASSES):
        for radius in (0.3, 0.9):
            c = mm[name].curve(radius)
            ref = reference_curve(frames, name, radius, per_class)
            assert len(ref) == len(c) > 0
            for k, (t, tp, kept, p, r) in enumerate(ref):
                assert (c.thresholds[k], c.tp[k], c.n_kept[k]) == (t, tp, kept)
                assert c.precision[k] == pytest.approx(p) and c.recall[k] == pytest.approx(r)
