"""`drow-eval` and `drow-eval tune` honour an MCAP log's evaluation region (`/ground_truth/region`):
labels and detections outside it are dropped before matching; `--whole-scan` ignores it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.evaluation.eval_builders import annotations, dets
from tests.evaluation.test_cli import drow_split, line  # noqa: F401 (drow_split: a fixture)
from drow_detect.data.ground_truth import CLASSES
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.data.region import POLYGON_STAMPED, REGION_TOPIC, Region
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from evaluation.cli import main
from evaluation.frames import EvalFrames, region_edge_keep, region_keep
from evaluation.matching import distances, max_matching_size, within

# the square 0 <= x <= 4, |y| <= 2 (laser frame)
SQUARE = Region(np.array([[0.0, -2.0], [4.0, -2.0], [4.0, 2.0], [0.0, 2.0]]), "laser")

# Hand-worked case, radius 0.5 m, persons only (wheelchair and walker annotated empty).
# Frame 1: person P1 (2, 0) inside, P2 (6, 0) outside.
#   (7, 1) 0.95 outside, nothing near     whole scan: FP          region: dropped
#   (2.1, 0) 0.9 inside                   TP on P1
#   (6, 0.1) 0.8 outside                  whole scan: TP on P2    region: dropped (P2 too)
# Frame 2: person P3 (1, 1) inside.
#   (1, 1.1) 0.7 inside                   TP on P3
#   (4, 0) 0.6 on the region's edge       FP (an edge point counts as inside)
# Region: 2 GT; 0.9 TP, 0.7 TP, 0.6 FP -> P/R (1, 1/2), (1, 1), (2/3, 1): AP 1, peak-F1 1.
# Whole scan: 3 GT; 0.95 FP, 0.9 TP, 0.8 TP, 0.7 TP, 0.6 FP -> (0, 0), (1/2, 1/3), (2/3, 2/3),
#   (3/4, 1), (3/5, 1): AP = 1/3 (0 + 1/2)/2 + 1/3 (1/2 + 2/3)/2 + 1/3 (2/3 + 3/4)/2 = 37/72,
#   peak-F1 = 2 (3/4) / (3/4 + 1) = 6/7.
HAND = [
    (1000.0, annotations(0, {"person": [(2.0, 0.0), (6.0, 0.0)]}),
     dets((7.0, 1.0, 0.95, "person"), (2.1, 0.0, 0.9, "person"), (6.0, 0.1, 0.8, "person"))),
    (1000.5, annotations(1, {"person": [(1.0, 1.0)]}),
     dets((1.0, 1.1, 0.7, "person"), (4.0, 0.0, 0.6, "person"))),
]


def write_log(path, region: Region | None = SQUARE, frame_id: str = "laser", frames=None):
    with McapLogWriter(path) as w:
        for k, (t, ann, _) in enumerate(HAND if frames is None else frames):
            w.write_scan("/scan", Scan.drow(np.full(450, 5.0), stamp=t, frame_id=frame_id))
            if region is not None and k == 0:
                w.write(REGION_TOPIC, POLYGON_STAMPED,
                        region.to_message({"sec": int(t), "nanosec": 0}), t)
            w.write_annotations(t, frame_id, ann)
    return path


@pytest.fixture
def hand_log(tmp_path):
    log = write_log(tmp_path / "hand.mcap")
    jsonl = tmp_path / "hand.jsonl"
    jsonl.write_text("".join(line(k, t, d) + "\n" for k, (t, _, d) in enumerate(HAND)))
    return log, jsonl


def run_eval(tmp_path, name, *args):
    out = tmp_path / name
    assert main([*map(str, args), "--out", str(out), "--no-plots", "-q"]) == 0
    return json.loads((out / "metrics.json").read_text()), (out / "report.md").read_text()


def check_region_numbers(m):
    h = m["radius_0.5"]
    for name in ("agnostic", "person"):
        assert h[name]["ap"] == pytest.approx(1.0)
        assert h[name]["peak_f1"] == pytest.approx(1.0)
        assert (h[name]["n_gt"], h[name]["n_det"]) == (2, 3)
    assert m["region"] == {"applied": True, "frame_id": "laser", "vertices": 4, "frames": 2,
                           "labels_total": 3, "labels_outside": 1, "labels_dropped": 1,
                           "detections_total": 5, "detections_outside": 2,
                           "detections_dropped": 2}


def check_whole_scan_numbers(m):
    h = m["radius_0.5"]
    for name in ("agnostic", "person"):
        assert h[name]["ap"] == pytest.approx(37 / 72, abs=1e-9)
        assert h[name]["peak_f1"] == pytest.approx(6 / 7)
        assert (h[name]["n_gt"], h[name]["n_det"]) == (3, 5)
    assert m["region"]["applied"] is False
    assert (m["region"]["labels_outside"], m["region"]["detections_outside"]) == (1, 2)
    assert (m["region"]["labels_dropped"], m["region"]["detections_dropped"]) == (0, 0)


def test_detections_path_drops_what_lies_outside_the_region(hand_log, tmp_path):
    log, jsonl = hand_log
    m, report = run_eval(tmp_path, "region", "--data", log, "--detections", jsonl)
    check_region_numbers(m)
    assert "evaluation region: applied" in report
    assert "1 of 3 labels and 2 of 5 detections lay outside it and were dropped" in report
    m, report = run_eval(tmp_path, "whole", "--data", log, "--detections", jsonl, "--whole-scan")
    check_whole_scan_numbers(m)
    assert "evaluation region: ignored (`--whole-scan`" in report


def test_a_log_without_region_scores_the_whole_scan(hand_log, tmp_path):
    _, jsonl = hand_log
    log = write_log(tmp_path / "plain.mcap", region=None)
    m, report = run_eval(tmp_path, "plain", "--data", log, "--detections", jsonl)
    assert m["region"] is None and "evaluation region: none" in report
    assert m["radius_0.5"]["person"]["ap"] == pytest.approx(37 / 72, abs=1e-9)


@dataclass
class _Det:
    x: float
    y: float
    score: float
    cls: str
    probs: dict = field(default_factory=dict)


class StubDetector:
    """Gives the hand detections of the scan with that stamp (what `--model` runs)."""

    classes = CLASSES
    temporal = False
    config = None

    stream = Detector.stream  # the real batching loop over the stub's detect_batch

    def detect_batch(self, scans, inputs=None):
        by_stamp = {t: d for t, _, d in HAND}
        out = []
        for s in scans:
            d = by_stamp[min(by_stamp, key=lambda t: abs(t - s.stamp))]
            out.append([_Det(float(x), float(y), float(sc), c)
                        for (x, y), sc, c in zip(d.xy, d.score, d.cls)])
        return out


def test_model_path_drops_what_lies_outside_the_region(hand_log, tmp_path, monkeypatch):
    import drow_detect.detector as detector_mod

    monkeypatch.setattr(detector_mod.Detector, "load", staticmethod(lambda path: StubDetector()))
    log, _ = hand_log
    m, _ = run_eval(tmp_path, "model", "--data", log, "--model", tmp_path / "stub.pt")
    check_region_numbers(m)
    m, _ = run_eval(tmp_path, "model_whole", "--data", log, "--model", tmp_path / "stub.pt",
                    "--whole-scan")
    check_whole_scan_numbers(m)


def test_a_drow_folder_has_no_region(drow_split, tmp_path):  # noqa: F811
    split, jsonl = drow_split
    m, report = run_eval(tmp_path, "drow", "--data", split, "--detections", jsonl)
    w, _ = run_eval(tmp_path, "drow_whole", "--data", split, "--detections", jsonl,
                    "--whole-scan")
    assert m["region"] is None and w["region"] is None
    assert m["radius_0.5"] == w["radius_0.5"]
    assert m["radius_0.5"]["agnostic"]["ap"] == pytest.approx(143 / 180, abs=1e-9)


def test_a_region_in_another_laser_frame_is_an_error(hand_log, tmp_path, capsys):
    _, jsonl = hand_log
    other = Region(SQUARE.polygon, "laser_rear")
    log = write_log(tmp_path / "other.mcap", region=other)
    assert main(["--data", str(log), "--detections", str(jsonl), "--out", str(tmp_path / "o"),
                 "--no-plots", "-q"]) == 2
    err = capsys.readouterr().err
    assert "region is in frame 'laser_rear'" in err and "--whole-scan" in err
    # the whole scan needs no region: scored as a log without one
    m, _ = run_eval(tmp_path, "other_whole", "--data", log, "--detections", jsonl, "--whole-scan")
    assert m["region"] is None
    assert m["radius_0.5"]["person"]["ap"] == pytest.approx(37 / 72, abs=1e-9)


def test_build_takes_one_region_per_frame():
    frames = [(f"f{k}", ann, d) for k, (_, ann, d) in enumerate(HAND)]
    ef = EvalFrames.build(("person",), frames, [SQUARE, None])
    # frame 1 in the region: P1 and the detection at 0.9; frame 2 whole: all of it
    assert ef.gt_start.tolist() == [0, 1, 2] and ef.det_start.tolist() == [0, 1, 3]
    assert ef.det_score.tolist() == [0.9, 0.7, 0.6]
    assert ef.region is not None and ef.region.n_frames == 1
    assert (ef.region.labels_outside, ef.region.detections_outside) == (1, 2)
    assert region_keep(None, np.zeros((3, 2))).all()
    with pytest.raises(ValueError, match="fewer regions"):
        EvalFrames.build(("person",), frames, [SQUARE])
    with pytest.raises(ValueError, match="more regions"):
        EvalFrames.build(("person",), frames, [SQUARE, None, None])


def test_real_leigh_file_scores_perfect_detections_inside_its_region(realdata, tmp_path):
    """The real labelled file, with detections at every label plus one detection outside the
    region per scan: inside the region every detection is a true positive (AP 1); over the whole
    scan the outside ones are false positives."""
    path = realdata / "labelled" / "leigh_walking_person_3.mcap"
    if not path.is_file():
        pytest.skip(f"{path} not found (the labelled real recordings are not in ../shared)")
    from drow_detect.data.mcap_io import McapLog

    lines, n_labels = [], 0
    for stamp, fid, ann in McapLog(path).annotations():
        xy = ann.xy("person")
        n_labels += len(xy)
        ds = [{"x": float(x), "y": float(y), "score": 0.5, "class": "person"} for x, y in xy]
        ds.append({"x": 2.0, "y": -2.0, "score": 0.9, "class": "person"})  # at -45 degrees
        lines.append(json.dumps({"seq": None, "stamp": stamp, "frame_id": fid,
                                 "detections": ds}))
    jsonl = tmp_path / "perfect.jsonl"
    jsonl.write_text("\n".join(lines) + "\n")
    m, _ = run_eval(tmp_path, "real", "--data", path, "--detections", jsonl)
    person = m["radius_0.5"]["person"]
    assert person["ap"] == pytest.approx(1.0) and person["n_gt"] == n_labels == 242
    assert m["region"]["frame_id"] == "right_laser" and m["region"]["vertices"] == 32
    assert m["region"]["detections_dropped"] == m["n_frames"] == 175
    assert m["region"]["labels_dropped"] == 0
    w, _ = run_eval(tmp_path, "real_whole", "--data", path, "--detections", jsonl,
                    "--whole-scan")
    assert w["radius_0.5"]["person"]["n_det"] == 242 + 175
    # the 175 outside detections score highest: (P, R) = (0, 0) at 0.9, then (242/417, 1)
    assert w["radius_0.5"]["person"]["ap"] == pytest.approx(0.5 * 242 / 417, abs=1e-9)


# The region's edge tolerated (`--region-edge`), radius 0.5 m, persons; SQUARE as above.
# Frame 1: L1 (3.9, 0) inside on the edge, L2 (4.3, 1) outside (labelled), L3 (1, 0) inside.
#   a (4.2, 0) 0.9 outside, 0.3 from L1     strict: dropped (L1 missed)   edge: TP on L1
#   b (3.9, 1) 0.8 inside, 0.4 from L2      strict: FP                    edge: don't care
#   c (1.1, 0) 0.7 inside                   TP on L3
#   e (6, 0) 0.95 outside, nothing near     dropped
# Frame 2: L4 (3.8, -1) inside.
#   f (3.85, -1) 0.5 inside                 TP on L4
#   g (4.2, -1) 0.85 outside, 0.4 from L4   dropped: f inside matches L4 (inside preferred)
#   h (2, 1.5) 0.75 inside, nothing near    FP
# Strict: 3 GT; b FP, h FP, c TP, f TP -> (0, 0), (0, 0), (1/3, 1/3), (1/2, 2/3): AP 7/36.
# Edge: 3 GT; a TP, h FP, c TP, f TP -> (1, 1/3), (1/2, 1/3), (2/3, 2/3), (3/4, 1):
#   AP = 1/3 + 0 + 1/3 (1/2 + 2/3)/2 + 1/3 (2/3 + 3/4)/2 = 55/72. (Keeping g would give a
#   TP at 0.85 and f a FP; keeping b a FP at 0.8: other numbers.)
EDGE = [
    (1000.0, annotations(0, {"person": [(3.9, 0.0), (4.3, 1.0), (1.0, 0.0)]}),
     dets((4.2, 0.0, 0.9, "person"), (3.9, 1.0, 0.8, "person"), (1.1, 0.0, 0.7, "person"),
          (6.0, 0.0, 0.95, "person"))),
    (1000.5, annotations(1, {"person": [(3.8, -1.0)]}),
     dets((3.85, -1.0, 0.5, "person"), (4.2, -1.0, 0.85, "person"),
          (2.0, 1.5, 0.75, "person"))),
]


def test_region_edge_tolerated_hand_worked(tmp_path):
    log = write_log(tmp_path / "edge.mcap", frames=EDGE)
    jsonl = tmp_path / "edge.jsonl"
    jsonl.write_text("".join(line(k, t, d) + "\n" for k, (t, _, d) in enumerate(EDGE)))
    m, report = run_eval(tmp_path, "strict", "--data", log, "--detections", jsonl)
    assert m["radius_0.5"]["person"]["ap"] == pytest.approx(7 / 36, abs=1e-9)
    assert "edge_radius" not in m["region"]
    m, report = run_eval(tmp_path, "edge", "--data", log, "--detections", jsonl,
                         "--region-edge")
    h = m["radius_0.5"]["person"]
    assert h["ap"] == pytest.approx(55 / 72, abs=1e-9)
    assert (h["n_gt"], h["n_det"]) == (3, 4)
    assert m["region"] == {"applied": True, "frame_id": "laser", "vertices": 4, "frames": 2,
                           "labels_total": 4, "labels_outside": 1, "labels_dropped": 1,
                           "detections_total": 7, "detections_outside": 3,
                           "detections_dropped": 3, "edge_radius": 0.5,
                           "detections_outside_matched": 1, "detections_inside_dont_care": 1}
    assert "edge tolerated at 0.5 m" in report and "1 detections outside were scored" in report
    assert main(["--data", str(log), "--detections", str(jsonl), "--out",
                 str(tmp_path / "both"), "--region-edge", "--whole-scan", "-q"]) == 2
    out = tmp_path / "figure"
    assert main(["--data", str(log), "--detections", str(jsonl), "--out", str(out),
                 "--region-edge", "-q"]) == 0
    assert (out / "region_edge.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "](region_edge.png)" in (out / "report.md").read_text()


pts = st.lists(st.tuples(st.floats(-1.0, 5.0), st.floats(-3.0, 3.0)), max_size=6)


@settings(max_examples=200, deadline=None)
@given(gt=pts, det=pts)
def test_region_edge_keep_recovers_every_reachable_label(gt, det):
    """Against a brute-force maximum matching: with the edge tolerated, the labels inside that
    the kept detections can match are as many as any detections can; detections outside are
    kept only next to a label inside, and never more of them than that needs; an inside
    detection is dropped only next to a label outside."""
    g = np.array(gt, dtype=float).reshape(-1, 2)
    d = np.array(det, dtype=float).reshape(-1, 2)
    r = 0.5
    g_in, keep, n_out, n_dc = region_edge_keep(SQUARE, g, d, np.ones(len(d), bool), r)
    assert g_in.tolist() == region_keep(SQUARE, g).tolist()
    lab, ign = g[g_in], g[~g_in]
    inside = region_keep(SQUARE, d)

    def reach(mask):
        return max_matching_size(within(distances(d[mask], lab), r)) if len(lab) else 0

    assert reach(keep) == reach(np.ones(len(d), bool)) >= reach(inside)
    assert n_out == int((keep & ~inside).sum()) == reach(np.ones(len(d), bool)) - reach(inside)
    near_lab = within(distances(d, lab), r).any(axis=1) if len(lab) else np.zeros(len(d), bool)
    near_ign = within(distances(d, ign), r).any(axis=1) if len(ign) else np.zeros(len(d), bool)
    assert near_lab[keep & ~inside].all()
    assert n_dc == int((inside & ~keep).sum()) and near_ign[inside & ~keep].all()
