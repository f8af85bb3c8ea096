import json

import numpy as np
import pytest

from drow_detect.checkpoint import load_checkpoint, save_checkpoint
from drow_detect.config import DetectorConfig
from drow_detect.data.drow_dataset import DrowRecordingWriter
from drow_detect.data.ground_truth import CLASSES, Annotations
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.data.region import POLYGON_STAMPED, REGION_TOPIC, Region
from drow_detect.scan import DROW_N_BEAMS, Scan
from evaluation.pr import pr_curve
from drow_detect.detector import Detector
from evaluation.tune import (CachedScan, best_common_threshold_f1, cache_outputs, main,
                             score_voting, voting_frames)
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


# -- evaluation regions and pooled --data ----------------------------------------------------

SQUARE = Region(np.array([[0.0, -2.0], [4.0, -2.0], [4.0, 2.0], [0.0, 2.0]]), "laser")


def _votes(*centres, n=5):
    """Cached votes: `n` person windows (p = 0.9) voting at each centre (cell centres)."""
    xy = np.repeat(np.array(centres, dtype=float), n, axis=0)
    probs = np.tile([0.1, 0.0, 0.0, 0.9], (len(xy), 1))
    return xy, probs


def _person(seq, *xy):
    empty = np.zeros((0, 2))
    polar = np.array([[np.hypot(x, y), np.arctan2(y, x)] for x, y in xy]).reshape(-1, 2)
    return Annotations(seq, {"wheelchair": empty, "walker": empty, "person": polar})


def test_tune_objective_drops_what_lies_outside_the_region(tmp_path):
    # Scan A (region SQUARE): persons (2, 0) inside and (6, 0) outside; equal vote clusters
    # (equal scores) at (2, 0) TP, (6, 0) outside, (7, 1) outside. Scan B (no region): person
    # (6, 0); clusters at (6, 0) TP and (8, 0) FP. With per_class "all" only persons count:
    #   A in region: 1 TP / 1 det / 1 GT -> F1 1;   A whole: 2 TP / 3 det / 2 GT -> F1 0.8
    #   A in region + B: 2 TP / 3 det / 2 GT -> 0.8; A whole + B: 3 / 5 / 3 -> F1 0.75
    detector = Detector.load(save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig()))
    ann_a, ann_b = _person(0, (2.0, 0.0), (6.0, 0.0)), _person(1, (6.0, 0.0))
    xy_a, p_a = _votes((2.05, 0.05), (6.05, 0.05), (7.05, 1.05))
    xy_b, p_b = _votes((6.05, 0.05), (8.05, 0.05))
    a_in = CachedScan("a", ann_a, xy_a, p_a, SQUARE)
    a_whole = CachedScan("a", ann_a, xy_a, p_a)
    b = CachedScan("b", ann_b, xy_b, p_b)
    voting = detector.config.voting

    def objective(cached):
        return score_voting(detector, cached, voting, CLASSES, 0.5, "all")[0]

    ef = voting_frames(detector, [a_in], voting, CLASSES)
    assert ef.region.labels_outside == 1 and ef.region.detections_outside == 2
    assert objective([a_in]) == pytest.approx(1.0)
    assert objective([a_whole]) == pytest.approx(0.8)
    assert objective([a_in, b]) == pytest.approx(0.8)
    assert objective([a_whole, b]) == pytest.approx(0.75)


def _region_log(tmp_path):
    """An MCAP validation log with SQUARE as its region: per scan a wheelchair and a walker
    inside it and a person outside (4 scans: 12 labels, 4 outside)."""
    rng = np.random.default_rng(3)
    path = tmp_path / "val.mcap"
    with McapLogWriter(path) as w:
        for i in range(4):
            t = 200.0 + 0.1 * i
            w.write_scan("/scan", Scan.drow(rng.uniform(1.0, 6.0, DROW_N_BEAMS), stamp=t,
                                            seq=i, frame_id="laser"))
            if i == 0:
                w.write(REGION_TOPIC, POLYGON_STAMPED,
                        SQUARE.to_message({"sec": 200, "nanosec": 0}), t)
            polar = lambda x, y: np.array([[np.hypot(x, y), np.arctan2(y, x)]])  # noqa: E731
            w.write_annotations(t, "laser", Annotations(i, {
                "wheelchair": polar(2.0 + 0.1 * i, 0.3), "walker": polar(3.0, -0.5),
                "person": polar(-3.0, 1.0)}))
    return path


def test_cache_outputs_keeps_the_region_of_each_scan(tmp_path):
    val, ckpt = _val_split(tmp_path)
    log = _region_log(tmp_path)
    detector = Detector.load(ckpt)
    cached = cache_outputs(detector, log)
    assert len(cached) == 4 and all(cs.region is not None for cs in cached)
    np.testing.assert_allclose(cached[0].region.polygon, SQUARE.polygon)
    assert all(cs.region is None for cs in cache_outputs(detector, log, whole_scan=True))
    assert all(cs.region is None for cs in cache_outputs(detector, val))  # DROW: no region


def test_tune_cli_pools_several_data_paths_inside_their_regions(tmp_path):
    val, ckpt = _val_split(tmp_path)
    log = _region_log(tmp_path)
    out = tmp_path / "pooled.pt"
    assert main(["--model", str(ckpt), "--data", str(log), str(val), "--out", str(out),
                 "--trials", "2", "-q"]) == 0
    report = json.loads(out.with_suffix(".tuning.json").read_text())
    assert report["data"] == [str(log), str(val)]
    assert report["sources"] == [
        {"data": str(log), "scans": 4, "region": {"frame_id": "laser", "vertices": 4}},
        {"data": str(val), "scans": 6, "region": None}]
    reg = report["region"]
    assert reg["applied"] and reg["frames"] == 4
    assert (reg["labels_total"], reg["labels_dropped"]) == (12, 4)
    # the objective is the one of the pooled scans, the log's kept to its region
    detector = Detector.load(ckpt)
    pooled = cache_outputs(detector, log) + cache_outputs(detector, val)
    want, _ = score_voting(detector, pooled, detector.config.voting, report["classes"], 0.5,
                           report["per_class"])
    assert report["objective_before"] == pytest.approx(want)
    whole = tmp_path / "whole.pt"
    assert main(["--model", str(ckpt), "--data", str(log), str(val), "--out", str(whole),
                 "--trials", "1", "--whole-scan", "-q"]) == 0
    w = json.loads(whole.with_suffix(".tuning.json").read_text())
    assert w["region"] is None and w["sources"][0]["region"] is None


def test_cache_outputs_reads_a_folder_of_logs_each_with_its_region(tmp_path):
    _, ckpt = _val_split(tmp_path)
    folder = tmp_path / "logs"
    folder.mkdir()
    _region_log(tmp_path).rename(folder / "a.mcap")
    with McapLogWriter(folder / "b.mcap") as w:  # no region
        w.write_scan("/scan", Scan.drow(np.full(DROW_N_BEAMS, 4.0), stamp=5.0, frame_id="laser"))
        w.write_annotations(5.0, "laser", _person(0, (1.0, 0.0)))
    cached = cache_outputs(Detector.load(ckpt), folder)
    assert [cs.region is not None for cs in cached] == [True] * 4 + [False]
