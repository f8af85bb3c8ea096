"""Precision/recall against distance: the hand example, binning, and agreement with the curves."""

from __future__ import annotations

import numpy as np

from tests.evaluation.eval_builders import HAND_FRAMES, annotations, dets
from drow_detect.data.ground_truth import CLASSES
from evaluation.distance import bin_edges, bin_of, distance_curve
from evaluation.frames import EvalFrames
from evaluation.pr import match_frames


def test_bins():
    e = bin_edges(1.0, 15.0)
    assert e[0] == 0 and e[-1] == 15 and len(e) == 16
    assert bin_of(np.array([0.0, 0.99, 1.0, 14.5, 15.0, 40.0]), e).tolist() == [0, 0, 1, 14, 14, 14]


def test_hand_example_by_distance():
    frames = EvalFrames.build(CLASSES, HAND_FRAMES)
    mm = match_frames(frames, (0.5,))["agnostic"]
    e = bin_edges(1.0, 15.0)
    d = distance_curve(frames, mm, 0.5, 0.6, e)
    # GT: W1 at 2.0 m, W2 at 3.16 m, K1 at 4.0 m, all found at t = 0.6
    assert d.n_gt[:6].tolist() == [0, 0, 1, 1, 1, 0] and d.n_gt.sum() == 3
    np.testing.assert_array_equal(d.recall[2:5], [1, 1, 1])
    assert np.isnan(d.recall[0]) and np.isnan(d.recall[5])
    # detections: d5 1.41 m (FP), d1 2.1 and d2 2.01 (TP, duplicate), d4 3.23 (TP), d3 4.0 (TP)
    assert d.n_det[:5].tolist() == [0, 1, 2, 1, 1]
    np.testing.assert_array_equal(d.precision[1:5], [0, 0.5, 1, 1])
    high = distance_curve(frames, mm, 0.5, 0.8, e)  # d3 and d5 dropped: K1 missed
    np.testing.assert_array_equal(high.recall[2:5], [1, 1, 0])
    assert high.n_det[:5].tolist() == [0, 0, 2, 1, 0]
    j = high.to_json()
    assert j["precision"][0] is None and j["recall"][4] == 0.0 and len(j["bin_edges"]) == 16


def test_true_positives_agree_with_the_curve():
    rng = np.random.default_rng(5)
    items = []
    for i in range(80):
        objs = {"person": [tuple(p) for p in rng.uniform(-6, 6, (int(rng.integers(0, 5)), 2))]}
        ds = []
        for p in objs["person"]:
            if rng.random() < 0.8:
                ds.append((p[0] + rng.normal(0, .3), p[1] + rng.normal(0, .3), rng.random(),
                           "person"))
        for _ in range(int(rng.integers(0, 3))):
            ds.append((*rng.uniform(-6, 6, 2), rng.random(), "person"))
        items.append((f"f{i}", annotations(i, objs), dets(*ds)))
    frames = EvalFrames.build(("person",), items)
    mm = match_frames(frames, (0.3, 0.5))
    e = bin_edges(1.0, 8.0)
    for name in ("agnostic", "person"):
        for radius in (0.3, 0.5):
            c = mm[name].curve(radius)
            for k in (0, len(c) // 3, len(c) - 1):
                d = distance_curve(frames, mm[name], radius, c.thresholds[k], e)
                assert d.n_det_matched.sum() == d.n_gt_matched.sum() == c.tp[k]
                assert d.n_det.sum() == c.n_kept[k] and d.n_gt.sum() == c.n_gt
