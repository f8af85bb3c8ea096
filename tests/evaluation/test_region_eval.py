"""`drow-eval` and `drow-eval tune` honour an MCAP log's evaluation region (`/ground_truth/region`):
labels and detections outside it are dropped before matching; `--whole-scan` ignores it."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest

from tests.evaluation.eval_builders import annotations, dets
from tests.evaluation.test_cli import drow_split, line  # noqa: F401 (drow_split: a fixture)
from drow_detect.data.ground_truth import CLASSES
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.data.region import POLYGON_STAMPED, REGION_TOPIC, Region
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from evaluation.cli import main
from evaluation.frames import EvalFrames, pooled, region_keep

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


def write_log(path, region: Region | None = SQUARE, frame_id: str = "laser"):
    with McapLogWriter(path) as w:
        for k, (t, ann, _) in enumerate(HAND):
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


def test_pooled_region_summaries_add_up_and_keep_each_region():
    """Several logs pooled (a folder, `compare` over several logs) report every log's counts,
    not the first one's, and each distinct region once."""
    frames = [(f"f{k}", ann, d) for k, (_, ann, d) in enumerate(HAND)]
    whole = EvalFrames.build(("person",), frames, SQUARE).region
    a = EvalFrames.build(("person",), frames[:1], SQUARE)
    b = EvalFrames.build(("person",), frames[1:], Region(SQUARE.polygon.copy(), "laser"))
    both = pooled([a, b]).region
    assert both.to_json() == whole.to_json()
    assert (both.n_frames, both.labels_outside, both.detections_outside) == (2, 1, 2)
    c = EvalFrames.build(("person",), frames[1:], Region(SQUARE.polygon * 2.0, "laser"))
    assert len(pooled([a, c]).region.regions) == 2
    assert pooled([EvalFrames.build(("person",), frames, None), a]).region.n_frames == 1
    whole_scan = EvalFrames.build(("person",), frames[1:], SQUARE, apply_region=False)
    with pytest.raises(ValueError, match="some applied the region and some ignored it"):
        pooled([a, whole_scan])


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
