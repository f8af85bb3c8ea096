"""drow-track (`fusion.track_cli`): its reader of detections lines and the command."""

import json
import math

import pytest
import yaml

from drow_detect.detections_io import DetectionsFormatError
from drow_track.config import default_config_path
from drow_track.io_jsonl import read_tracks, write_jsonl
from evaluation.scenarios import scenario
from drow_track.types import Detection
from fusion.track_cli import main, read_detections
from tests.track_input import detection_record

CLASSES = ("wheelchair", "walker", "person")


def write_scenario(path, sc, pose=None):
    with open(path, "w") as f:
        for k, (t, dets) in enumerate(zip(sc.stamps, sc.scans)):
            write_jsonl(f, detection_record(k, float(t), dets, "laser" if pose else "odom", pose))


def test_detections_round_trip(tmp_path):
    sc = scenario("crossing", seed=0, duration=1.0)
    p = tmp_path / "d.jsonl"
    write_scenario(p, sc)
    scans = read_detections(p, CLASSES)
    assert [s.stamp for s in scans] == [float(t) for t in sc.stamps]
    assert [s.detections for s in scans] == sc.scans


def test_pose_moves_detections_into_odom(tmp_path):
    p = tmp_path / "d.jsonl"
    with open(p, "w") as f:
        write_jsonl(f, detection_record(0, 0.0, [Detection(1.0, 0.0, 0.9, {"walker": 0.8})], "laser",
                                        [2.0, 1.0, math.pi / 2]))
    d = read_detections(p, CLASSES)[0].detections[0]
    assert d.x == pytest.approx(2.0) and d.y == pytest.approx(2.0) and d.cls == "walker"


@pytest.mark.parametrize("bad, msg", [
    ("{not json", "not valid JSON"),
    ('{"seq": 1, "stamp": 0.1, "detections": [{"x": NaN, "y": 0, "score": 0.5}]}', "x must be a finite"),
    ('{"seq": 1, "stamp": 0.1, "detections": [{"x": 1, "y": 0, "score": 0.5, "class": "dog"}]}', "'dog'"),
    ('{"seq": 1, "detections": []}', "'stamp'"),
])
def test_malformed_line_names_file_and_line(tmp_path, bad, msg):
    p = tmp_path / "d.jsonl"
    good = '{"seq": 0, "stamp": 0.0, "frame_id": "odom", "detections": []}'
    p.write_text(good + "\n" + bad + "\n")
    with pytest.raises(DetectionsFormatError) as e:
        read_detections(p, CLASSES)
    assert f"{p}:2:" in str(e.value) and msg in str(e.value)


def test_unknown_class_can_be_dropped(tmp_path):
    p = tmp_path / "d.jsonl"
    p.write_text('{"seq": 1, "stamp": 0.1, "detections": [{"x": 1, "y": 0, "score": 0.5, "class": "dog"},'
                 ' {"x": 2, "y": 0, "score": 0.5, "class": "person"}]}\n')
    assert len(read_detections(p, CLASSES, drop_unknown=True)[0].detections) == 1


def test_cli_end_to_end_with_plot(tmp_path, capsys):
    sc = scenario("crossing", seed=1)
    det = tmp_path / "d.jsonl"
    write_scenario(det, sc, pose=[0.0, 0.0, 0.0])
    out, png = tmp_path / "t.jsonl", tmp_path / "t.png"
    steady = tmp_path / "steady.yaml"  # the scenario's clutter has no score (1.0), which the
    cfg = yaml.safe_load(default_config_path().read_text())  # start-up warm-up would confirm
    cfg["lifecycle"]["warmup_s"] = None
    steady.write_text(yaml.safe_dump(cfg))
    assert main(["--detections", str(det), "--out", str(out), "--plot", str(png), "--config",
                 str(steady)]) == 0
    recs = read_tracks(out)
    assert len(recs) == len(sc.stamps)
    ids = {t["id"] for r in recs for t in r["tracks"]}
    assert 2 <= len(ids) <= 4
    assert (capsys.readouterr().out.strip()
            == f"drow-track: {len(sc.stamps)} scans, {len(ids)} confirmed tracks -> {out}")
    t = recs[-1]["tracks"][0]
    assert recs[-1]["frame_id"] == "odom" and len(t["cov"]) == 4 and len(t["cov"][0]) == 4
    assert t["status"] in ("confirmed", "coasting") and t["class"] in CLASSES
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    tent = tmp_path / "t2.jsonl"
    assert main(["--detections", str(det), "--out", str(tent), "--include-tentative",
                 "--config", str(steady)]) == 0
    n_all = sum(len(r["tracks"]) for r in read_tracks(tent))
    assert n_all > sum(len(r["tracks"]) for r in recs)
    assert any(t["status"] == "tentative" for r in read_tracks(tent) for t in r["tracks"])


def test_cli_bad_input_exit_code(tmp_path, capsys):
    det = tmp_path / "d.jsonl"
    det.write_text("oops\n")
    assert main(["--detections", str(det), "--out", str(tmp_path / "o.jsonl")]) == 2
    assert f"{det}:1:" in capsys.readouterr().err
    det.write_text("")  # an empty file is refused, as drow-detect refuses an empty input
    assert main(["--detections", str(det), "--out", str(tmp_path / "o.jsonl"),
                 "--assume-fixed-frame"]) == 2
    assert "no detections lines" in capsys.readouterr().err
    assert not (tmp_path / "o.jsonl").exists()
    assert main(["--detections", str(tmp_path), "--out", str(tmp_path / "o.jsonl")]) == 2
    assert "a folder; give one detections file" in capsys.readouterr().err


def test_laser_frame_detections_without_pose_are_refused(tmp_path, capsys):
    det = tmp_path / "d.jsonl"
    det.write_text('{"seq": 0, "stamp": 0.0, "frame_id": "laser", "detections": '
                   '[{"x": 1.0, "y": 0.0, "score": 0.9, "class": "person"}]}\n')
    assert main(["--detections", str(det), "--out", str(tmp_path / "t.jsonl")]) == 2
    err = capsys.readouterr().err
    assert f"{det}:1" in err and "frame 'laser'" in err and "pose" in err and "drow-run" in err
    out = tmp_path / "new" / "dir" / "t.jsonl"  # parent folders are created
    assert main(["--detections", str(det), "--out", str(out), "--assume-fixed-frame"]) == 0
    assert out.is_file()


def test_the_tracker_needs_an_integer_seq_and_the_pose_of_another_frame(tmp_path):
    """The one reader takes `seq: null` (MCAP scans have none); the tracker's output needs a seq,
    so drow-track refuses such a line at its line, as it refuses a laser line without a pose."""
    p = tmp_path / "d.jsonl"
    good = '{"seq": 0, "stamp": 0.0, "frame_id": "odom", "detections": []}'
    p.write_text(good + '\n{"seq": null, "stamp": 0.1, "frame_id": "odom", "detections": []}\n')
    with pytest.raises(DetectionsFormatError, match=f"^{p}:2: seq must be an integer, got None$"):
        read_detections(p, CLASSES)
    p.write_text(good + '\n{"seq": 1, "stamp": 0.1, "frame_id": "laser", "detections": []}\n')
    with pytest.raises(DetectionsFormatError, match=f"^{p}:2: detections are in frame 'laser'"):
        read_detections(p, CLASSES)
    assert [s.seq for s in read_detections(p, CLASSES, assume_fixed=True)] == [0, 1]
