"""`drow-eval` end to end on a tiny DROW split and an MCAP log, with detections from JSON Lines."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.evaluation.eval_builders import HAND_FRAMES
from drow_detect.data.drow_dataset import DrowRecordingWriter
from drow_detect.data.ground_truth import CLASSES, Annotations
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.scan import Scan
from evaluation.cli import main

RADII_KEYS = ["radius_0.1", "radius_0.3", "radius_0.5", "radius_0.7", "radius_0.9"]


def det_json(d, i):
    out = {"x": float(d.xy[i, 0]), "y": float(d.xy[i, 1]), "score": float(d.score[i]),
           "class": d.cls[i]}
    if np.isfinite(d.probs[i]).all():
        out["probs"] = dict(zip(CLASSES, d.probs[i].tolist()))
    return out


def line(seq, stamp, d=None, frame_id="laser"):
    ds = [] if d is None else [det_json(d, i) for i in range(len(d.score))]
    return json.dumps({"seq": seq, "stamp": stamp, "frame_id": frame_id, "detections": ds})


@pytest.fixture
def drow_split(tmp_path):
    """Recording `a`: scans seq 0..9, the hand frames A, B, C annotated at seq 1, 2, 3.
    Recording `b`: seq 0..4, seq 2 annotated empty (the same seq as frame B: joined by stamp)."""
    split = tmp_path / "test"
    lines = []
    with DrowRecordingWriter(split, "a") as w:
        for seq in range(10):
            t = 100.0 + 0.077 * seq
            ann = HAND_FRAMES[seq - 1][1] if 1 <= seq <= 3 else None
            w.add(Scan.drow(np.full(450, 5.0), stamp=t, seq=seq), (0.0, 0.0, 0.0), ann)
            det = HAND_FRAMES[seq - 1][2] if 1 <= seq <= 3 else HAND_FRAMES[0][2]
            lines.append(line(seq, round(t, 6), det))  # unannotated scans: ignored
    with DrowRecordingWriter(split, "b") as w:
        for seq in range(5):
            t = 500.0 + 0.077 * seq
            ann = Annotations(seq, {c: np.zeros((0, 2)) for c in CLASSES}) if seq == 2 else None
            w.add(Scan.drow(np.full(450, 5.0), stamp=t, seq=seq), (0.0, 0.0, 0.0), ann)
            lines.append(line(seq, round(t, 6)))
    jsonl = tmp_path / "dets.jsonl"
    jsonl.write_text("\n".join(lines) + "\n")
    return split, jsonl


def check_hand_metrics(m):
    for key in RADII_KEYS:
        assert set(m[key]) == {"agnostic", *CLASSES}
        for s in m[key].values():
            assert {"ap", "peak_f1", "eer", "n_gt", "n_det"} <= set(s)
    h = m["radius_0.5"]
    assert h["agnostic"]["ap"] == pytest.approx(143 / 180, abs=1e-9)
    assert h["agnostic"]["peak_f1"] == pytest.approx(0.75)
    assert h["agnostic"]["eer"] == pytest.approx(2 / 3)
    assert (h["agnostic"]["n_gt"], h["agnostic"]["n_det"]) == (3, 5)
    assert h["agnostic"]["max_recall"] == 1.0 and h["person"]["max_recall"] is None
    assert h["wheelchair"]["ap"] == pytest.approx(11 / 12, abs=1e-9)
    # the default per-class protocol ("all"): the wheelchair-classed d3 still finds the walker
    assert m["per_class"] == "all"
    assert h["walker"]["ap"] == pytest.approx(0.25) and h["person"]["ap"] is None


def test_cli_drow_split_end_to_end(drow_split, tmp_path, capsys):
    split, jsonl = drow_split
    out = tmp_path / "out"
    assert main(["--data", str(split), "--out", str(out), "--detections", str(jsonl)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    check_hand_metrics(m)
    assert m["n_frames"] == 4 and m["data"] == str(split) and m["model"] == str(jsonl)
    assert m["distance"]["agnostic"]["threshold"] == 0.6
    report = (out / "report.md").read_text()
    assert "| agnostic | 0.794 | 0.750 | 0.667 |" in report and "pr_curves.png" in report
    assert "| 0.600 / 1.000 | 1.000 | 3 | 5 |" in report  # P / R at peak-F1, max recall
    for name in ("pr_curves.png", "pr_radii.png", "pr_distance.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    summary = capsys.readouterr().out
    assert "4 frames" in summary and "AP 0.794, peak-F1 0.750, EER 0.667;" in summary  # 3 digits
    assert "AP by class: wheelchair 0.917, walker 0.250, person -;" in summary  # 11/12, none


def test_cli_options(drow_split, tmp_path):
    split, jsonl = drow_split
    out = tmp_path / "out"
    assert main(["--data", str(split), "--out", str(out), "--detections", str(jsonl),
                 "--classes", "wheelchair", "walker", "--threshold", "0.8", "--no-plots",
                 "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert set(m["radius_0.5"]) == {"agnostic", "wheelchair", "walker"}
    # agnostic now over wheelchairs and walkers only: the same 3 centres, the same detections
    assert m["radius_0.5"]["agnostic"]["ap"] == pytest.approx(143 / 180, abs=1e-9)
    assert m["distance"]["agnostic"]["threshold"] == 0.8
    assert not (out / "pr_curves.png").exists()


def test_cli_malformed_line_names_file_and_line(drow_split, tmp_path, capsys):
    split, jsonl = drow_split
    text = jsonl.read_text().splitlines()
    text[1] = text[1].replace('"score": 0.9', '"score": "high"')
    jsonl.write_text("\n".join(text) + "\n")
    assert main(["--data", str(split), "--out", str(tmp_path / "o"), "--detections",
                 str(jsonl)]) == 2
    err = capsys.readouterr().err
    assert f"{jsonl}:2:" in err and "score must be a finite number, got 'high'" in err


def test_cli_missing_detections_is_an_error(drow_split, tmp_path, capsys):
    split, jsonl = drow_split
    kept = [ln for ln in jsonl.read_text().splitlines() if '"seq": 3,' not in ln]
    jsonl.write_text("\n".join(kept) + "\n")
    assert main(["--data", str(split), "--out", str(tmp_path / "o"), "--detections",
                 str(jsonl)]) == 2
    assert "no detections line (first: a:3)" in capsys.readouterr().err


def test_cli_mcap_joined_by_stamp(tmp_path, capsys):
    log = tmp_path / "log.mcap"
    lines = []
    with McapLogWriter(log) as w:
        for k, (_, ann, det) in enumerate(HAND_FRAMES):
            t = 1000.0 + 0.5 * k
            w.write_scan("/scan", Scan.drow(np.full(450, 5.0), stamp=t, frame_id="laser"))
            w.write_annotations(t, "laser", ann)
            lines.append(line(k, t + 0.0004, det))  # within 1 ms
            # another laser at the same stamp: must not be joined to these annotations
            lines.append(line(k, t, HAND_FRAMES[0][2], frame_id="laser_rear"))
    jsonl = tmp_path / "dets.jsonl"
    jsonl.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["--data", str(log), "--out", str(out), "--detections", str(jsonl),
                 "--no-plots", "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    check_hand_metrics(m)
    assert m["n_frames"] == 3
    # 2 ms off is too far
    jsonl.write_text("\n".join(ln.replace(".0004", ".002") for ln in lines) + "\n")
    assert main(["--data", str(log), "--out", str(out), "--detections", str(jsonl), "-q"]) == 2
    assert "no detections line within 1 ms" in capsys.readouterr().err


def test_cli_drow_line_of_another_recording_is_not_joined(drow_split, tmp_path, capsys):
    split, jsonl = drow_split
    # drop recording a's line for seq 2: recording b's seq 2 (another stamp) must not stand in
    kept = [ln for ln in jsonl.read_text().splitlines()
            if not ('"seq": 2,' in ln and '"stamp": 100.' in ln)]
    jsonl.write_text("\n".join(kept) + "\n")
    assert main(["--data", str(split), "--out", str(tmp_path / "o"), "--detections",
                 str(jsonl)]) == 2
    err = capsys.readouterr().err
    assert "only with another stamp" in err and "a:2" in err


def test_cli_truncated_csv_line_names_the_line_not_the_annotations(drow_split, tmp_path, capsys):
    split, jsonl = drow_split
    csv = split / "a.bag.csv"
    rows = csv.read_text().splitlines()
    rows[2] = ",".join(rows[2].split(",")[:100])  # line 3 is seq 2, annotated (frame B)
    csv.write_text("\n".join(rows) + "\n")
    assert main(["--data", str(split), "--out", str(tmp_path / "o"), "--detections",
                 str(jsonl)]) == 2
    err = capsys.readouterr().err
    assert f"{csv}:3: expected seq, t and 450 ranges, got 98 ranges" in err
    assert "has no scan" not in err
