import json

import numpy as np
import pytest

from drow_detect.checkpoint import load_checkpoint, save_checkpoint
from drow_detect.config import DetectorConfig
from drow_detect.data.drow_dataset import DrowRecordingWriter
from drow_detect.data.ground_truth import Annotations
from drow_detect.scan import DROW_N_BEAMS, Scan
from evaluation.pr import pr_curve
from drow_detect.detector import Detector
from evaluation.tune import best_common_threshold_f1, cache_outputs, main, score_voting
from tests.detect.helpers import random_net


def _brute(curves_in):
    """max over every T of sum_c F1_c(T), recomputed from the raw (score, gain) lists."""
    ts = sorted({s for scores, _, _ in curves_in for s in scores})
    best = 0.0
    for t in ts:
        total = 0.0
        for scores, gains, n_gt in curves_in:
            keep = [g for s, g in zip(scores, gains) if s >= t]
            if keep and n_gt:
                total += 2 * sum(keep) / (len(keep) + n_gt)
        best = max(best, total)
    return best


def test_common_threshold_objective_equals_brute_force():
    rng = np.random.default_rng(4)
    for _ in range(30):
        raw = []
        for _c in range(3):
            n = int(rng.integers(0, 8))
            scores = np.round(rng.random(n), 1)  # ties on purpose
            gains = (rng.random(n) < 0.6).astype(int)
            raw.append((scores.tolist(), gains.tolist(), int(gains.sum() + rng.integers(0, 3))))
        curves = {f"c{i}": pr_curve(np.array(s), np.array(g), n) for i, (s, g, n) in
                  enumerate(raw)}
        value, t = best_common_threshold_f1(curves)
        assert value == pytest.approx(_brute(raw))


def test_hand_case_common_threshold():
    # class a: scores 0.9 (TP), 0.5 (FP), 1 GT; class b: 0.6 (TP), 0.4 (TP), 2 GT
    a = pr_curve(np.array([0.9, 0.5]), np.array([1, 0]), 1)
    b = pr_curve(np.array([0.6, 0.4]), np.array([1, 1]), 2)
    # T=0.9: 1 + 0 ; T=0.6: 1 + 2/3 ; T=0.5: 2/3 + 2/3 ; T=0.4: 2/3 + 1  -> best 5/3
    value, t = best_common_threshold_f1({"a": a, "b": b})
    assert value == pytest.approx(5 / 3)
    assert t in (0.6, 0.4)


def _val_split(tmp_path, net_seed=2):
    rng = np.random.default_rng(0)
    with DrowRecordingWriter(tmp_path / "val", "rec") as w:
        for i in range(6):
            r = rng.uniform(1.0, 6.0, DROW_N_BEAMS)
            cen = np.array([[2.0 + 0.1 * i, 0.3], [3.0, -0.5]])
            w.add(Scan.drow(r, stamp=i * 0.1, seq=i),
                  annotations=Annotations(i, {"wheelchair": cen[:1], "walker": cen[1:],
                                              "person": np.zeros((0, 2))}))
    return tmp_path / "val", save_checkpoint(tmp_path / "m.pt", random_net(3, seed=net_seed),
                                             DetectorConfig())


def test_tune_cli_writes_a_checkpoint_with_tuned_voting(tmp_path):
    val, ckpt = _val_split(tmp_path)
    out = tmp_path / "tuned.pt"
    assert main(["--model", str(ckpt), "--data", str(val), "--out", str(out),
                 "--trials", "6", "-q"]) == 0
    _, cfg = load_checkpoint(out)
    report = json.loads(out.with_suffix(".tuning.json").read_text())
    assert len(report["history"]) == 6
    # trial 0 is the untuned voting, so tuning can only keep or improve the objective
    assert report["history"][0]["threshold"] == DetectorConfig().voting.threshold
    assert report["objective_after"] >= report["objective_before"]
    best = max(report["history"], key=lambda h: h["objective"])
    assert cfg.voting.threshold == pytest.approx(best["threshold"])
    assert cfg.voting.class_weights["walker"] == pytest.approx(best["w_walker"])


def test_tune_scores_with_the_evaluation_per_class_protocol(tmp_path):
    # with this network the two protocols give different objectives (0.166 against 0.095)
    val, ckpt = _val_split(tmp_path, net_seed=0)
    detector = Detector.load(ckpt)
    cached = cache_outputs(detector, val)
    seen = set()
    for per_class in ("all", "argmax"):
        cfg = tmp_path / f"{per_class}.yaml"
        cfg.write_text(f"per_class: {per_class}\n")
        out = tmp_path / f"{per_class}.pt"
        assert main(["--model", str(ckpt), "--data", str(val), "--out", str(out),
                     "--trials", "1", "--config", str(cfg), "-q"]) == 0
        report = json.loads(out.with_suffix(".tuning.json").read_text())
        want, _ = score_voting(detector, cached, detector.config.voting, report["classes"], 0.5,
                               per_class)
        assert report["per_class"] == per_class
        assert report["objective_before"] == pytest.approx(want)
        seen.add(round(report["objective_before"], 6))
    assert len(seen) == 2
