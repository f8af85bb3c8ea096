import json

import numpy as np
import pytest

from drow_detect.checkpoint import save_checkpoint
from drow_detect.config import DetectorConfig
from drow_detect.data.drow_dataset import DrowRecordingWriter
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.detect_cli import main
from drow_detect.detections_io import read_jsonl
from drow_detect.detector import Detector
from drow_detect.scan import DROW_N_BEAMS, Scan
from tests.detect.helpers import random_net


def _scans(n):
    rng = np.random.default_rng(0)
    return [Scan.drow(rng.uniform(1.0, 8.0, DROW_N_BEAMS), stamp=50.0 + i / 13, seq=i)
            for i in range(n)]


def test_detect_cli_on_drow_folder_matches_the_library(tmp_path):
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    scans = _scans(5)
    with DrowRecordingWriter(tmp_path / "test", "rec") as w:
        for s in scans:
            w.add(s, annotations=Annotations(s.seq, {c: np.zeros((0, 2)) for c in
                                                     ("wheelchair", "walker", "person")})
                  if s.seq == 2 else None)
    out = tmp_path / "dets.jsonl"
    assert main([str(tmp_path / "test"), "--out", str(out), "--model", str(ckpt),
                 "--plot", str(tmp_path / "png"), "--plot-every", "4"]) == 0
    lines = list(read_jsonl(out))
    assert [l.seq for l in lines] == [0, 1, 2, 3, 4] and lines[0].frame_id == "laser"
    first = json.loads(out.read_text().splitlines()[0])
    assert set(first) == {"seq", "stamp", "frame_id", "detections"}
    # the CLI's detections equal the library's on the scans as read back from the files
    det = Detector.load(ckpt)
    from drow_detect.data.drow_dataset import read_split
    back = list(read_split(tmp_path / "test")[0].scans())
    for line, ref in zip(lines, det.detect_batch(back)):
        assert len(line.detections) == len(ref)
        for a, b in zip(line.detections, ref):
            assert (a.x, a.y, a.cls) == (b.x, b.y, b.cls)
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == [
        "laser_000000.png", "laser_000002.png", "laser_000004.png"]  # every 4th + annotated


def test_plot_draws_every_annotated_scan_of_an_mcap_log_with_its_own_laser(tmp_path):
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    log = tmp_path / "ann.mcap"
    empty = {c: np.zeros((0, 2)) for c in ("wheelchair", "walker", "person")}
    with McapLogWriter(log) as w:
        for s in _scans(7):
            w.write_scan("/front", s)
            w.write_scan("/back", s.replace(frame_id="back"))
            if s.seq in (1, 3, 6):  # stamps a little off, as float seconds round-trip them
                w.write_annotations(s.stamp + 3e-7, "laser", Annotations(s.seq, empty))
            if s.seq == 5:  # another laser's annotation is not this one's
                w.write_annotations(s.stamp, "back", Annotations(s.seq, empty))
    assert main([str(log), "--topic", "/front", "--out", str(tmp_path / "d.jsonl"), "--model",
                 str(ckpt), "--plot", str(tmp_path / "png"), "--plot-every", "100"]) == 0
    assert sorted(p.name for p in (tmp_path / "png").iterdir()) == [
        "laser_000000.png", "laser_000001.png", "laser_000003.png", "laser_000006.png"]
    # the back laser's scans share the front's stamps: only their own frame's annotation joins
    assert main([str(log), "--topic", "/back", "--out", str(tmp_path / "b.jsonl"), "--model",
                 str(ckpt), "--plot", str(tmp_path / "pngb"), "--plot-every", "100"]) == 0
    assert sorted(p.name for p in (tmp_path / "pngb").iterdir()) == [
        "back_000000.png", "back_000005.png"]
    one = tmp_path / "one.mcap"  # one annotation: scans before and after it look it up too
    with McapLogWriter(one) as w:
        for s in _scans(7):
            w.write_scan("/front", s)
            if s.seq == 3:
                w.write_annotations(s.stamp, "laser", Annotations(s.seq, empty))
    assert main([str(one), "--out", str(tmp_path / "d1.jsonl"), "--model", str(ckpt), "--plot",
                 str(tmp_path / "png1"), "--plot-every", "100"]) == 0
    assert sorted(p.name for p in (tmp_path / "png1").iterdir()) == [
        "laser_000000.png", "laser_000003.png"]


def test_detect_cli_on_mcap_needs_a_topic_when_several(tmp_path, capsys):
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    log = tmp_path / "two.mcap"
    with McapLogWriter(log) as w:
        for s in _scans(3):
            w.write_scan("/front", s)
            w.write_scan("/back", s.replace(frame_id="back"))
    out = tmp_path / "d.jsonl"
    assert main([str(log), "--out", str(out), "--model", str(ckpt)]) == 2
    assert "choose a LaserScan topic" in capsys.readouterr().err
    assert main([str(log), "--out", str(out), "--model", str(ckpt), "--topic", "/back"]) == 0
    lines = list(read_jsonl(out))
    assert len(lines) == 3 and {l.frame_id for l in lines} == {"back"}


def test_detect_cli_without_shipped_model_or_bad_input_errors(tmp_path, capsys):
    assert main([str(tmp_path / "missing"), "--out", str(tmp_path / "d.jsonl"),
                 "--model", str(tmp_path / "nope.pt")]) == 2
    assert "nope.pt" in capsys.readouterr().err
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    assert main([str(tmp_path / "missing"), "--out", str(tmp_path / "d.jsonl"),
                 "--model", str(ckpt)]) == 2
    assert "missing" in capsys.readouterr().err
    assert not (tmp_path / "d.jsonl").exists()  # the input is checked before the output is made


@pytest.mark.parametrize("batch", ["7", "full"])  # full: the error comes right after a full batch
@pytest.mark.parametrize("annotated", [False, True])  # True: as every simulated or labelled log
def test_detect_cli_writes_every_readable_scan_of_a_truncated_log(tmp_path, capsys, batch,
                                                                  annotated):
    from drow_detect.data.mcap_io import McapLog, McapReadError

    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    log = tmp_path / "full.mcap"
    empty = {c: np.zeros((0, 2)) for c in ("wheelchair", "walker", "person")}
    with McapLogWriter(log, chunk_size=20_000) as w:
        for s in _scans(120):
            w.write_scan("/scan", s)
            if annotated:  # the annotation topics end at the cut too
                w.write_annotations(s.stamp, "laser", Annotations(s.seq, empty))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    readable = []
    try:
        for s in McapLog(cut).scans("/scan"):
            readable.append(s.seq)
    except McapReadError:
        pass
    assert 10 < len(readable) < 120
    out = tmp_path / "d.jsonl"
    size = str(len(readable)) if batch == "full" else batch
    assert main([str(cut), "--out", str(out), "--model", str(ckpt), "--batch", size]) == 2
    err = capsys.readouterr().err
    assert "cut.mcap" in err and f"the output is partial: {len(readable)} scans written" in err
    assert [l.seq for l in read_jsonl(out)] == readable
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".partial")] == []


def test_writer_numbers_scans_without_seq(tmp_path):
    from drow_detect.data.drow_dataset import read_split

    with DrowRecordingWriter(tmp_path / "s", "r") as w:
        for s in _scans(3):
            w.add(s.replace(seq=None))
    assert [s.seq for s in read_split(tmp_path / "s")[0].scans()] == [0, 1, 2]


def test_detect_cli_publishes_above_operating_thresholds_unless_all(tmp_path):
    from drow_detect.config import CalibrationConfig
    base = Detector.load(save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig()))
    with DrowRecordingWriter(tmp_path / "test", "rec") as w:
        for s in _scans(6):
            w.add(s)
    from drow_detect.data.drow_dataset import read_split
    scans = list(read_split(tmp_path / "test")[0].scans())  # as stored (rounded ranges)
    every = [d for ds in base.detect_batch(scans) for d in ds]
    assert len(every) > 4
    cut = float(np.median([d.score for d in every]))
    det = base.with_calibration(CalibrationConfig(thresholds={c: cut for c in base.classes}))
    ckpt = save_checkpoint(tmp_path / "t.pt", det.model, det.config)
    out_pub, out_all = tmp_path / "pub.jsonl", tmp_path / "all.jsonl"
    assert main([str(tmp_path / "test"), "--out", str(out_pub), "--model", str(ckpt)]) == 0
    assert main([str(tmp_path / "test"), "--out", str(out_all), "--model", str(ckpt), "--all"]) == 0
    pub = [d for l in read_jsonl(out_pub) for d in l.detections]
    alld = [d for l in read_jsonl(out_all) for d in l.detections]
    assert len(alld) == len(every)
    assert len(pub) == sum(d.score >= cut for d in every) and all(d.score >= cut for d in pub)


def test_temporal_model_on_a_log_without_odometry_needs_stationary(tmp_path):
    from drow_detect.config import TemporalConfig
    cfg = DetectorConfig(temporal=TemporalConfig(scans=3))
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3, in_channels=3), cfg)
    log = tmp_path / "still.mcap"
    with McapLogWriter(log) as w:
        for s in _scans(5):
            w.write_scan("/scan", s)
    out = tmp_path / "d.jsonl"
    assert main([str(log), "--out", str(out), "--model", str(ckpt)]) == 2
    assert main([str(log), "--out", str(out), "--model", str(ckpt), "--stationary"]) == 0
    assert len(list(read_jsonl(out))) == 5


def _one_scan_log(path):
    with McapLogWriter(path) as w:
        for s in _scans(3):
            w.write_scan("/scan", s)
    return path


@pytest.mark.parametrize("case", ["input", "input_other_path", "model", "folder", "under_file",
                                  "plot_under_file"])
def test_detect_cli_refuses_bad_outputs_and_never_touches_its_input(tmp_path, capsys, case):
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    log = _one_scan_log(tmp_path / "x.mcap")
    before, model_before = log.read_bytes(), ckpt.read_bytes()
    out = {"input": str(log), "input_other_path": str(tmp_path / "." / ".." / tmp_path.name /
                                                     "x.mcap"),
           "model": str(ckpt), "folder": str(tmp_path), "under_file": str(log / "d.jsonl"),
           "plot_under_file": str(tmp_path / "d.jsonl")}[case]
    extra = ["--plot", str(log / "png")] if case == "plot_under_file" else []
    assert main([str(log), "--out", out, "--model", str(ckpt), *extra]) == 2
    err = capsys.readouterr().err.strip()
    expected = {"input": "is an input of this run", "input_other_path": "is an input of this run",
                "model": "is an input of this run", "folder": "is a folder",
                "under_file": "is a file, not a folder", "plot_under_file": "is a file, not a folder"}
    assert err.startswith("drow-detect: error: ") and expected[case] in err
    assert len(err.splitlines()) == 1
    assert log.read_bytes() == before and ckpt.read_bytes() == model_before
    assert not (tmp_path / "d.jsonl").exists()


def test_detect_cli_one_line_errors_for_unwritable_and_unreadable(tmp_path, capsys):
    import os
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    log = _one_scan_log(tmp_path / "x.mcap")
    cases = [([str(log), "--out", os.devnull, "--model", str(ckpt)], 0, None)]
    if os.path.exists("/dev/full"):
        cases.append(([str(log), "--out", "/dev/full", "--model", str(ckpt)], 2,
                      "/dev/full: No space left on device"))
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(bytes(range(256)) * 8)
    cases += [([str(text), "--out", str(tmp_path / "d.jsonl"), "--model", str(ckpt)], 2,
               "notes.txt: not an input drow-detect reads"),
              ([str(log), "--out", str(tmp_path / "d.jsonl"), "--model", str(garbage)], 2,
               "garbage.pt: not a DROW checkpoint")]
    for argv, rc, message in cases:
        assert main(argv) == rc
        err = capsys.readouterr().err.strip()
        if message is not None:  # the progress bar may come first; the error is one line
            assert message in err.splitlines()[-1] and "Traceback" not in err, err
            assert err.splitlines()[-1].startswith("drow-detect: error: ")
            assert "weights_only" not in err


def test_detect_cli_rejects_counts_below_one(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([str(tmp_path / "x.mcap"), "--out", "d.jsonl", "--max-scans", "-1"])
    assert e.value.code == 2
    assert "--max-scans: must be at least 1, got -1" in capsys.readouterr().err


def test_a_scan_with_more_beams_than_the_cap_is_refused():
    from drow_detect.config import InferenceConfig
    det = Detector(random_net(3), DetectorConfig(inference=InferenceConfig(max_beams=500)))
    assert len(det.detect_batch([Scan(np.full(500, 3.0), -1.0, 0.004)])) == 1
    with pytest.raises(ValueError, match="501 beams, more than inference.max_beams = 500"):
        det.detect(Scan(np.full(501, 3.0), -1.0, 0.004, frame_id="laser"))
    # in a stream the scans of its batch before the refused one still come out, then the error
    scans = [Scan(np.full(500, 3.0), -1.0, 0.004, stamp=float(k)) for k in range(5)]
    scans[3] = Scan(np.full(501, 3.0), -1.0, 0.004, stamp=3.0)
    got = []
    with pytest.raises(ValueError, match="stamp 3.000000.*501 beams"):
        for scan, payload, _ in det.stream(((s, None, k) for k, s in enumerate(scans)), 8):
            got.append(payload)
    assert got == [0, 1, 2]


@pytest.mark.parametrize("field, value, words", [
    ("score", float("nan"), r"detections\[0\]\.score must be a finite number"),
    ("score", 1.5, r"detections\[0\]\.score must be in"),
    ("x", float("inf"), r"detections\[0\]\.x must be a finite number")])
def test_detections_reader_refuses_impossible_values(tmp_path, field, value, words):
    good = {"seq": 0, "stamp": 1.0, "frame_id": "laser",
            "detections": [{"x": 1.0, "y": 2.0, "score": 0.5, "class": "person",
                            "probs": {"person": 0.9}}]}
    bad = json.loads(json.dumps(good))
    bad["detections"][0][field] = value
    p = tmp_path / "d.jsonl"
    p.write_text(json.dumps(good) + "\n" + json.dumps(bad) + "\n")
    got = []
    with pytest.raises(ValueError, match=f"d.jsonl:2: bad detections line: {words}"):
        for line in read_jsonl(p):
            got.append(line.seq)
    assert got == [0]


@pytest.mark.parametrize("temporal", [False, True])
def test_poses_put_each_line_in_odom_so_drow_track_takes_a_moving_robot(tmp_path, temporal):
    """`--poses`: each line carries the laser's pose in odom, the odometry at the scan's stamp
    composed with the laser mount (hand-worked: base (x, 1, pi/2) with a mount 0.25 m forward
    puts the laser at (x, 1.25, pi/2)); drow-track then tracks the lines without
    --assume-fixed-frame. A temporal model's lines get the same poses."""
    import math

    from drow_detect.config import TemporalConfig
    from fusion.track_cli import main as track_main

    n_ch = 3 if temporal else 1
    cfg = DetectorConfig(temporal=TemporalConfig(scans=3)) if temporal else DetectorConfig()
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3, in_channels=n_ch), cfg)
    log = tmp_path / "moving.mcap"
    with McapLogWriter(log) as w:
        for k, s in enumerate(_scans(4)):
            w.write_odometry("/odom", s.stamp, 0.1 * k, 1.0, math.pi / 2)
            w.write_scan("/scan", s)
    out = tmp_path / "d.jsonl"
    assert main([str(log), "--out", str(out), "--model", str(ckpt), "--poses", "--all",
                 "--laser-mount", "0.25", "0", "0"]) == 0
    lines = list(read_jsonl(out))
    assert len(lines) == 4
    for k, line in enumerate(lines):
        assert line.pose == pytest.approx((0.1 * k, 1.25, math.pi / 2), abs=1e-9)
    assert track_main(["--detections", str(out), "--out", str(tmp_path / "t.jsonl")]) == 0
    plain = tmp_path / "plain.jsonl"  # without --poses: laser-frame lines, no pose
    assert main([str(log), "--out", str(plain), "--model", str(ckpt), "--all"]
                + (["--laser-mount", "0.25", "0", "0"] if temporal else [])) == 0
    assert all(line.pose is None for line in read_jsonl(plain))
