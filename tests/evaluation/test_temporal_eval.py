"""A temporal detector through every command: drow-detect, drow-eval (DROW folder and MCAP log)
and drow-eval tune, cross-checked against the detector run by hand along the sequence."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drow_detect.checkpoint import save_checkpoint
from drow_detect.config import DetectorConfig, TemporalConfig
from drow_detect.data.drow_dataset import read_split
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.data.sources import recording_odometry
from drow_detect.detect_cli import main as detect_main
from drow_detect.detector import Detector
from drow_detect.poses import compose
from evaluation.cli import main as eval_main
from evaluation.tune import main as tune_main
from tests.detect.test_temporal import random_temporal_net
from tests.synthetic import moving_split

MOUNT = (0.25, 0.0, 0.0)


@pytest.fixture()
def temporal_case(tmp_path):
    split = moving_split(tmp_path / "test", 20, seed=5, annotate_every=4, mount=MOUNT)
    voting = DetectorConfig().voting.model_copy(update={"threshold": 0.05})
    cfg = DetectorConfig(temporal=TemporalConfig(scans=3, stride=2, laser_mount=MOUNT),
                         voting=voting)
    ckpt = save_checkpoint(tmp_path / "t.pt", random_temporal_net(3, seed=9), cfg)
    return split, ckpt


def assert_same_metrics(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for name in a:
        for k in ("ap", "peak_f1", "eer", "n_gt", "n_det"):
            if a[name][k] is None:
                assert b[name][k] is None, (name, k)
            else:
                assert a[name][k] == pytest.approx(b[name][k], abs=1e-9), (name, k)


def eval_metrics(out, data, *args) -> dict:
    """metrics.json of `drow-eval --data DATA --out OUT ARGS -q --no-plots` (which must succeed)."""
    assert eval_main(["--data", str(data), "--out", str(out), *map(str, args), "-q",
                      "--no-plots"]) == 0
    return json.loads((out / "metrics.json").read_text())


def by_hand(split, ckpt):
    """Detections of every scan from Detector.detect_sequence with laser poses by hand."""
    det = Detector.load(ckpt)
    (rec,) = read_split(split)
    odom = recording_odometry(rec)
    scans = list(rec.scans())
    poses = [compose(odom.at(s.stamp), MOUNT) for s in scans]
    return scans, rec, list(det.detect_sequence(zip(scans, poses), batch_scans=3))


def test_drow_detect_runs_a_temporal_model_along_the_sequence(temporal_case, tmp_path):
    split, ckpt = temporal_case
    scans, _, want = by_hand(split, ckpt)
    out = tmp_path / "dets.jsonl"
    assert detect_main([str(split), "--out", str(out), "--model", str(ckpt), "--batch", "4"]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert [ln["seq"] for ln in lines] == [s.seq for s in scans]
    assert sum(len(w) for w in want) > 0
    for ln, w in zip(lines, want):
        assert [d["class"] for d in ln["detections"]] == [d.cls for d in w]
        np.testing.assert_allclose(np.reshape([[d["x"], d["y"]] for d in ln["detections"]], (-1, 2)),
                                   np.reshape([[d.x, d.y] for d in w], (-1, 2)), atol=1e-5)
    # a mount given on the command line changes the alignment, hence the detections
    other = tmp_path / "other.jsonl"
    assert detect_main([str(split), "--out", str(other), "--model", str(ckpt),
                        "--laser-mount", "-0.5", "0.3", "0.2"]) == 0
    assert other.read_text() != out.read_text()


def test_drow_eval_of_a_temporal_model_equals_its_detections_file(temporal_case, tmp_path):
    split, ckpt = temporal_case
    jsonl = tmp_path / "dets.jsonl"
    assert detect_main([str(split), "--out", str(jsonl), "--model", str(ckpt)]) == 0
    ma = eval_metrics(tmp_path / "a", split, "--model", ckpt)
    mb = eval_metrics(tmp_path / "b", split, "--detections", jsonl)
    assert ma["radius_0.5"]["agnostic"]["n_det"] > 0
    for key in ("radius_0.3", "radius_0.5"):
        assert_same_metrics(ma[key], mb[key])


def test_drow_eval_of_a_temporal_model_on_mcap_equals_the_drow_folder(temporal_case, tmp_path):
    split, ckpt = temporal_case
    scans, rec, _ = by_hand(split, ckpt)
    odom = rec.odometry
    log = tmp_path / "run.mcap"
    with McapLogWriter(log) as w:
        for scan, row in zip(scans, odom):
            w.write_odometry("/odom", scan.stamp, row[2], row[3], row[4])
            w.write_scan("/scan", scan)
            ann = rec.annotations.get(scan.seq)
            if ann is not None:
                w.write_annotations(scan.stamp, scan.frame_id, ann)
    ma = eval_metrics(tmp_path / "a", split, "--model", ckpt)
    mb = eval_metrics(tmp_path / "b", log, "--model", ckpt)
    assert ma["n_frames"] == mb["n_frames"] == 5
    assert ma["radius_0.5"]["agnostic"]["n_det"] > 0
    assert_same_metrics(ma["radius_0.5"], mb["radius_0.5"])


def test_tune_runs_a_temporal_model(temporal_case, tmp_path):
    split, ckpt = temporal_case
    out = tmp_path / "tuned.pt"
    assert tune_main(["--model", str(ckpt), "--data", str(split), "--out", str(out),
                      "--trials", "3", "-q"]) == 0
    tuned = Detector.load(out)
    assert tuned.temporal and tuned.config.temporal.laser_mount == MOUNT
    # another robot's mount given on the command line is stored with the tuned model
    other = tmp_path / "other.pt"
    assert tune_main(["--model", str(ckpt), "--data", str(split), "--out", str(other),
                      "--trials", "1", "--laser-mount", "0.1", "0.0", "0.0", "-q"]) == 0
    assert Detector.load(other).config.temporal.laser_mount == (0.1, 0.0, 0.0)


def test_drow_eval_laser_mount_option_changes_a_temporal_model_s_inputs(temporal_case, tmp_path):
    split, ckpt = temporal_case
    ma = eval_metrics(tmp_path / "a", split, "--model", ckpt)
    mb = eval_metrics(tmp_path / "b", split, "--model", ckpt, "--laser-mount", -1.0, 0.5, 0.4)
    assert ma["radius_0.5"]["agnostic"] != mb["radius_0.5"]["agnostic"]


def test_a_temporal_model_on_data_without_odometry_is_a_clear_error(tmp_path, capsys):
    from tests.synthetic import synthetic_split
    split = synthetic_split(tmp_path / "s", 3, seed=0)
    cfg = DetectorConfig(temporal=TemporalConfig(scans=2))
    ckpt = save_checkpoint(tmp_path / "t.pt", random_temporal_net(2), cfg)
    assert eval_main(["--data", str(split), "--out", str(tmp_path / "o"), "--model", str(ckpt),
                      "-q"]) == 2
    assert "odom2: a temporal model needs the recording's odometry" in capsys.readouterr().err
