"""`drow-eval --model`: the detector run on the fly gives the same numbers as its JSON Lines.

Uses the real `drow_detect.detector.Detector` with an untrained network (its detections are
arbitrary but deterministic); skipped where the detector package is not importable.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.evaluation.eval_builders import HAND_FRAMES
from drow_detect.data.drow_dataset import DrowRecordingWriter
from drow_detect.scan import Scan
from evaluation.cli import main

detector_mod = pytest.importorskip("drow_detect.detector")


def test_model_path_equals_jsonl_path(tmp_path):
    from drow_detect.checkpoint import save_checkpoint
    from drow_detect.config import DetectorConfig
    from drow_detect.network import DrowNet

    cfg = DetectorConfig()
    ckpt = save_checkpoint(tmp_path / "m.pt", DrowNet.from_config(cfg), cfg)
    rng = np.random.default_rng(0)
    split = tmp_path / "test"
    scans = []
    with DrowRecordingWriter(split, "a") as w:
        for seq in range(6):
            r = np.full(450, 6.0)
            r[rng.integers(0, 440, 3)[:, None] + np.arange(8)] = rng.uniform(1.5, 4.0, (3, 1))
            scan = Scan.drow(np.round(r, 3), stamp=10.0 + 0.077 * seq, seq=seq)
            ann = HAND_FRAMES[seq % 3][1] if seq % 2 == 0 else None
            w.add(scan, None, ann)
            scans.append(scan)
    det = detector_mod.Detector.load(ckpt)
    found = det.detect_batch(scans)
    jsonl = tmp_path / "d.jsonl"
    jsonl.write_text("".join(json.dumps({"seq": s.seq, "stamp": s.stamp, "frame_id": "laser",
                                         "detections": [d.to_json() for d in ds]}) + "\n"
                             for s, ds in zip(scans, found)))
    out_m, out_j = tmp_path / "m", tmp_path / "j"
    assert main(["--data", str(split), "--out", str(out_m), "--model", str(ckpt),
                 "--no-plots", "-q"]) == 0
    assert main(["--data", str(split), "--out", str(out_j), "--detections", str(jsonl),
                 "--no-plots", "-q"]) == 0
    m = json.loads((out_m / "metrics.json").read_text())
    j = json.loads((out_j / "metrics.json").read_text())
    assert m["model"] == str(ckpt) and m["n_frames"] == 3
    n_det = sum(len(found[s]) for s in (0, 2, 4))
    assert n_det > 0 and m["radius_0.5"]["agnostic"]["n_det"] == n_det
    for key in ("radius_0.1", "radius_0.5", "radius_0.9"):
        assert m[key] == j[key]


def test_decimate_runs_the_model_on_every_kth_beam_of_the_annotated_scans(tmp_path, capsys):
    """--decimate 2 scores what the model finds on each annotated scan's every other beam
    (phase = the frame's index mod 2) against the unchanged labels: the same numbers as those
    detections given as a file; refused with --detections or K < 1."""
    from drow_detect.checkpoint import save_checkpoint
    from drow_detect.config import DetectorConfig
    from drow_detect.network import DrowNet

    cfg = DetectorConfig()
    ckpt = save_checkpoint(tmp_path / "m.pt", DrowNet.from_config(cfg), cfg)
    rng = np.random.default_rng(1)
    split = tmp_path / "test"
    annotated = []
    with DrowRecordingWriter(split, "a") as w:
        for seq in range(6):
            r = np.full(450, 6.0)
            r[rng.integers(0, 440, 3)[:, None] + np.arange(8)] = rng.uniform(1.5, 4.0, (3, 1))
            scan = Scan.drow(np.round(r, 3), stamp=10.0 + 0.077 * seq, seq=seq)
            ann = HAND_FRAMES[seq % 3][1] if seq % 2 == 0 else None
            w.add(scan, None, ann)
            if ann is not None:
                annotated.append(scan)
    det = detector_mod.Detector.load(ckpt)
    found = det.detect_batch([s.decimated(2, i % 2) for i, s in enumerate(annotated)])
    whole = det.detect_batch(annotated)
    assert any(len(a) != len(b) or any(x.x != y.x for x, y in zip(a, b))
               for a, b in zip(found, whole))  # the case differs from whole scans
    jsonl = tmp_path / "d.jsonl"
    jsonl.write_text("".join(json.dumps({"seq": s.seq, "stamp": s.stamp, "frame_id": "laser",
                                         "detections": [d.to_json() for d in ds]}) + "\n"
                             for s, ds in zip(annotated, found)))
    out_m, out_j = tmp_path / "m", tmp_path / "j"
    assert main(["--data", str(split), "--out", str(out_m), "--model", str(ckpt),
                 "--decimate", "2", "--no-plots", "-q"]) == 0
    assert main(["--data", str(split), "--out", str(out_j), "--detections", str(jsonl),
                 "--no-plots", "-q"]) == 0
    m = json.loads((out_m / "metrics.json").read_text())
    j = json.loads((out_j / "metrics.json").read_text())
    assert m["model"] == f"{ckpt} on 1 beam in 2"
    for key in ("radius_0.1", "radius_0.5", "radius_0.9"):
        assert m[key] == j[key]
    capsys.readouterr()
    assert main(["--data", str(split), "--out", str(tmp_path / "x"), "--detections",
                 str(jsonl), "--decimate", "2", "-q"]) == 2
    assert "--decimate" in capsys.readouterr().err
    assert main(["--data", str(split), "--out", str(tmp_path / "y"), "--decimate", "0",
                 "-q"]) == 2
    assert "--decimate 0" in capsys.readouterr().err


def test_a_scan_too_short_to_decimate_is_an_error_naming_the_file_and_scan():
    from evaluation.cli import _decimated
    from evaluation.frames import EvalDataError

    scans = [(Scan(np.ones(5), 0.0, 0.01, 0.0, 10.0, stamp=1.0), None),
             (Scan(np.ones(1), 0.0, 0.01, 0.0, 10.0, stamp=2.0), None)]  # phase 1 of 1 beam
    got = _decimated(Path("log.mcap"), iter(scans), 2)
    first, _ = next(got)
    assert first.ranges.size == 3
    with pytest.raises(EvalDataError, match=r"log\.mcap: scan 1 \(stamp 2\.000000\): decimation"):
        next(got)
