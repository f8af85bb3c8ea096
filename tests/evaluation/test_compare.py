"""drow-eval compare: single-scan against tracked PR on the same scans of a log."""

import json
import math

import numpy as np
import pytest

from drow_track.types import Track, TrackStatus
from drow_detect.data.ground_truth import GtFrame, GtObject
from evaluation.compare import main, mot_frame, resampled_ap, tracks_in_laser
from evaluation.frames import DetArrays, EvalFrames, pooled
from evaluation.pr import AGNOSTIC, average_precision
from evaluation.report import evaluate
from tests.evaluation.eval_builders import annotations


def _track(x, y, conf=0.9, probs=None):
    return Track(1, TrackStatus.CONFIRMED, np.array([x, y, 0.0, 0.0]), np.eye(4),
                 probs or {"wheelchair": 0.1, "walker": 0.2, "person": 0.7}, conf, 5, 5, 0)


def test_tracks_move_into_the_laser_frame_with_confidence_and_belief():
    # laser at (1, 1) facing +y: odom (2, 1) is 1 m to its right, i.e. laser (0, -1)
    d = tracks_in_laser([_track(2.0, 1.0), _track(1.0, 3.0, conf=0.4)], (1.0, 1.0, math.pi / 2))
    np.testing.assert_allclose(d.xy, [[0.0, -1.0], [2.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(d.score, [0.9, 0.4])
    assert d.cls == ("person", "person")
    np.testing.assert_allclose(d.probs[0], [0.1, 0.2, 0.7])
    assert tracks_in_laser([], (0.0, 0.0, 0.0)).xy.shape == (0, 2)


def _frames(seed: int, n: int = 12) -> EvalFrames:
    rng = np.random.default_rng(seed)
    items = []
    for f in range(n):
        gt = rng.uniform(1, 5, (int(rng.integers(0, 4)), 2))
        det_xy = np.concatenate([gt + rng.normal(0, 0.2, gt.shape),
                                 rng.uniform(1, 5, (int(rng.integers(0, 3)), 2))])
        k = len(det_xy)
        dets = DetArrays(det_xy, rng.uniform(0, 1, k), ("person",) * k,
                         np.tile([0.0, 0.0, 1.0], (k, 1)))
        items.append((f"f{f}", annotations(f, {"person": [tuple(p) for p in gt]}), dets))
    return EvalFrames.build(("person",), items)


def test_a_resample_scores_like_the_frames_it_draws():
    """Cross-check against the protocol itself: all frames once give the full AP; every frame
    twice gives the AP of the frames pooled twice; a subset gives that subset's AP."""
    ef = _frames(3)
    res = evaluate(ef)
    mm = res.matches[AGNOSTIC]
    n = ef.n_frames
    full = average_precision(res.curves[AGNOSTIC][0.5])
    assert resampled_ap(mm, 0.5, np.arange(n)) == pytest.approx(full)
    twice = evaluate(pooled([ef, ef]))
    assert resampled_ap(mm, 0.5, np.r_[np.arange(n), np.arange(n)]) == pytest.approx(
        average_precision(twice.curves[AGNOSTIC][0.5]))
    sub = np.array([1, 4, 5, 9])
    part = EvalFrames.build(("person",), [
        (ef.labels[f], annotations(f, {"person": [tuple(p) for p in
                                            ef.gt_xy[ef.gt_start[f]:ef.gt_start[f + 1]]]}),
         DetArrays(ef.det_xy[ef.det_start[f]:ef.det_start[f + 1]],
                   ef.det_score[ef.det_start[f]:ef.det_start[f + 1]],
                   ("person",) * int(ef.det_start[f + 1] - ef.det_start[f]),
                   np.tile([0.0, 0.0, 1.0], (int(ef.det_start[f + 1] - ef.det_start[f]), 1))))
        for f in sub])
    assert resampled_ap(mm, 0.5, sub) == pytest.approx(
        average_precision(evaluate(part).curves[AGNOSTIC][0.5]))


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory):
    from evaluation.sim.cli import main as sim_main

    out = tmp_path_factory.mktemp("sim")
    assert sim_main(["--out", str(out), "--split", "test", "--scans", "120", "--seed", "5",
                     "--format", "mcap"]) == 0
    return next((out / "test").glob("*.mcap"))


def test_compare_scores_three_modes_on_every_scan(sim_log, tmp_path):
    out = tmp_path / "cmp"
    assert main(["--data", str(sim_log), "--out", str(out), "--bootstrap", "30", "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["n_frames"] == 120  # every scan of the full ground truth, not the annotated 5 %
    for mode in ("single", "tracked", "tracked_gnn"):
        head = m[mode]["radius_0.5"]["agnostic"]
        assert head["n_gt"] > 100 and head["ap"] is not None and head["n_det"] > 0
    d = m["differences"]["tracked"]["agnostic"]
    assert d["difference"] == pytest.approx(d["ap_tracked"] - d["ap_single"])
    lo, hi = d["ci95"]
    assert lo <= d["difference"] <= hi and d["bootstrap_samples"] == 30
    assert m["single"]["radius_0.5"]["agnostic"]["ap"] == pytest.approx(d["ap_single"])
    (row,) = m["logs"]
    assert row["missing"] == 0 and row["pipeline"]["tracked"]["tracked"] == 120
    assert (out / "pr_compare.png").stat().st_size > 10_000
    assert "tracked - single" in (out / "report.md").read_text()
    for mode in ("tracked", "tracked_gnn"):  # identities from /ground_truth/objects
        at5, at75 = m["mot"][mode]["0.5"], m["mot"][mode]["0.75"]
        assert at5["mota"] <= 1 and 0 <= at5["idf1"] <= 1 and 0 <= at5["hota"] <= 1
        assert 0 < at5["motp"] <= 0.5 and at75["motp"] <= 0.75
        assert at75["mota"] >= at5["mota"] and at75["idf1"] >= at5["idf1"]  # looser radius
    assert "MOT (object identities" in (out / "report.md").read_text()
    for mode in ("single", "tracked", "tracked_gnn"):
        rel = m["reliability"][mode]
        assert 0 <= rel["ece"] <= 1 and rel["n_detections"] == m[mode]["radius_0.5"][
            "agnostic"]["n_det"]
    for mode in ("tracked", "tracked_gnn"):  # existence: right when matching any class
        ex, own = m["existence_reliability"][mode], m["reliability"][mode]
        assert ex["n_detections"] == own["n_detections"]
        right = lambda r: sum(b["accuracy"] * b["n"] for b in r["bins"] if b["n"])  # noqa: E731
        assert right(ex) >= right(own)  # a track of the right class matches some object too
    assert m["tracker_calibration"] is not None and "are calibrated" in (
        out / "report.md").read_text()
    assert (out / "reliability.png").is_file()
    # the simulator's unlabelled objects in view are don't care; strict numbers beside them
    assert m["dont_care"] > 0 and m["block_scans"] == 130
    for mode in ("single", "tracked", "tracked_gnn"):
        assert 0 <= m["strict"][mode]["ap"]["agnostic"] <= 1
    # by kind: every labelled object-scan is of exactly one kind
    assert set(m["by_kind"]) == {"just_born", "after_gap", "sparse", "standing", "other"}
    assert sum(k["n_objects"] for k in m["by_kind"].values()) == m["single"]["radius_0.5"][
        "agnostic"]["n_gt"]
    assert m["by_kind"]["just_born"]["n_objects"] > 0 and m["by_kind"]["other"]["n_objects"] > 0
    # reach: the agnostic curve's last recall, per kind and overall, bounded by AP below
    for mode in ("single", "tracked", "tracked_gnn"):
        top = m[mode]["radius_0.5"]["agnostic"]
        assert top["ap"] <= top["max_recall"] <= 1
        for k in m["by_kind"].values():
            assert k["max_recall"][mode] is None or 0 <= k["max_recall"][mode] <= 1
    # MHT against GNN on MOTA / IDF1 / switches, the point values those of the MOT table
    md = m["mot_differences"]["0.5"]
    assert md["mota"]["difference_whole_logs"] == pytest.approx(
        m["mot"]["tracked"]["0.5"]["mota"] - m["mot"]["tracked_gnn"]["0.5"]["mota"])
    assert md["chunks"] >= 1 and len(md["idf1"]["ci95"]) == 2
    assert m["mot_strict"]["tracked"]["0.5"]["mota"] is not None
    report = (out / "report.md").read_text()
    assert "By object" in report and "MHT against one hypothesis" in report
    assert "Reach (agnostic recall" in report and "reach single / tracked" in report
    # where each side's items lie, at its own peak-F1 threshold, over every scored scan
    for mode in ("single", "tracked", "tracked_gnn"):
        fs = m["false_positive_sources"][mode]
        assert fs["frames"] == 120
        assert fs["threshold"] == m[mode]["radius_0.5"]["agnostic"]["threshold_at_peak_f1"]
        assert fs["counts"]["on_object"] > 0 and set(fs["counts"]) == {
            "on_object", "near_wheelchair", "near_walker", "near_person", "near_other", "away"}
    # single: the detector's detections; tracked: the published tracks (fewer items, as the
    # tracker drops detections scored under its floor and publishes only confirmed tracks)
    n_single = sum(m["false_positive_sources"]["single"]["counts"].values())
    n_tracked = sum(m["false_positive_sources"]["tracked"]["counts"].values())
    assert n_single != n_tracked
    assert "Where the scored items lie" in report
    n_gt = m["single"]["radius_0.5"]["agnostic"]["n_gt"]  # each class's labels in its row
    assert f"| agnostic | {n_gt} | " in report
    # the DROW protocol's annotated share only
    ann = tmp_path / "ann"
    assert main(["--data", str(sim_log), "--out", str(ann), "--bootstrap", "0",
                 "--annotated-only", "--no-plots", "-q"]) == 0
    m2 = json.loads((ann / "metrics.json").read_text())
    assert 0 < m2["n_frames"] < 120
    assert m2["mot"]["tracked"]["0.5"] is None  # annotations carry no identities
    assert "false_positive_sources" not in m2  # nor the unlabelled objects near which items lie
    assert m2["differences"]["tracked"]["agnostic"]["ci95"] is None


def test_compare_refuses_what_it_cannot_replay(sim_log, tmp_path, capsys):
    drow = tmp_path / "drow"
    drow.mkdir()
    assert main(["--data", str(drow), "--out", str(tmp_path / "o")]) == 2
    assert "no MCAP logs in this folder (compare replays" in capsys.readouterr().err
    assert main(["--data", str(sim_log), "--out", str(sim_log.parent)]) == 2
    err = capsys.readouterr().err
    assert "drow-eval compare: error:" in err and str(sim_log.parent) in err
    assert sim_log.is_file()  # the input is left as it was


def test_compare_refuses_a_log_none_of_whose_scans_reach_the_tracker(sim_log, tmp_path, capsys):
    import yaml

    from fusion.config import default_fusion_config_path

    cfg = yaml.safe_load(default_fusion_config_path().read_text())
    cfg["base_frame"] = "no_such_base"  # no laser has a mount: every scan is dropped
    cfg["odometry"]["source"] = "stationary"
    path = tmp_path / "fusion.yaml"
    path.write_text(yaml.safe_dump(cfg))
    out = tmp_path / "o"
    assert main(["--data", str(sim_log), "--out", str(out), "--fusion-config", str(path),
                 "--no-plots", "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{sim_log}: none of the 120 scans could be tracked" in err and "no_mount" in err
    assert not (out / "metrics.json").exists()  # no report of zeros


def test_mot_frames_hold_laser_frame_positions_velocities_and_the_region():
    from drow_detect.data.region import Region

    # laser at (1, 1) facing +y; a track at odom (2, 1) moving +x (1 m/s): in the laser frame
    # it is at (0, -1) moving -y
    t = Track(7, TrackStatus.CONFIRMED, np.array([2.0, 1.0, 1.0, 0.0]), np.eye(4),
              {"person": 1.0}, 0.9, 5, 5, 0)
    gt = GtFrame(3, 0.5, (GtObject(4, "person", 0.1, -1.0, 0.0, -1.0),
                          GtObject(5, "walker", 5.0, 5.0)))
    f = mot_frame(0.5, gt, [t], (1.0, 1.0, math.pi / 2))
    (tr,) = f.tracks
    assert tr.id == 7 and (tr.x, tr.y) == pytest.approx((0.0, -1.0))
    assert (tr.vx, tr.vy) == pytest.approx((0.0, -1.0))
    assert [o.id for o in f.objects] == [4, 5] and f.objects[0].vy == -1.0
    square = Region(np.array([[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]]), "laser")
    inside = mot_frame(0.5, gt, [t], (1.0, 1.0, math.pi / 2), square)
    assert [o.id for o in inside.objects] == [4] and len(inside.tracks) == 1
