"""fusion.self_mask: the robot's own body in its lasers' scans (masking it; finding it in a log),
`drow-self-mask`, and `drow-eval negatives --fusion-config`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drow_detect.checkpoint import save_checkpoint
from drow_detect.config import DetectorConfig
from drow_detect.data.mcap_io import McapLog, McapLogWriter
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from evaluation.cli import main as eval_main
from fusion.config import load_fusion_config
from fusion.self_mask import SelfMask, beams_in_intervals, find_self_mask
from fusion.self_mask_cli import main as self_mask_main
from tests.detect.helpers import random_net

N, A0, INC = 541, np.radians(-135.0), np.radians(0.5)  # beam i at -135 + 0.5 i deg


def _moving_robot(n_scans: int, seed: int = 0) -> list[Scan]:
    """A robot driving through a room: walls at 1.5-8 m that change every scan, its own body
    at beams 0-9 (0.2 m, 5 mm noise), and a near thing at beams 300-305 that moves (0.2-0.6 m)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n_scans):
        r = rng.uniform(1.5, 8.0) + 0.5 * np.sin(np.arange(N) / rng.uniform(20, 60))
        r[:10] = 0.2 + rng.normal(0, 0.005, 10)
        r[300:306] = rng.uniform(0.2, 0.6)
        r[rng.integers(12, N, 20)] = 0.0  # no returns (off the body: a body return always comes)
        out.append(Scan(r, A0, INC, 0.05, 20.0, stamp=1.0 + 0.08 * i, frame_id="laser", seq=i))
    return out


def test_find_self_mask_finds_the_body_not_a_moving_near_thing_nor_far_walls():
    intervals, ev = find_self_mask(_moving_robot(60), margin_beams=1)
    # beams 0..9 widened by one beam (beam 10), each beam half an increment wide either side
    assert intervals == [(-135.25, -129.75)]
    assert ev["beams"] == 11 and ev["scans"] == 60
    assert beams_in_intervals(_moving_robot(1)[0].angles, intervals).sum() == 11


def test_find_self_mask_of_a_standing_robot_names_a_near_wall_too():
    scans = []
    for s in _moving_robot(30):  # a wall 0.5 m away at beams 200-219 for the whole log
        r = s.ranges.copy()
        r[200:220] = 0.5
        scans.append(s.replace(ranges=r))
    intervals, _ = find_self_mask(scans, margin_beams=0)
    assert intervals == [(-135.25, -130.25), (-35.25, -25.25)]


def test_find_self_mask_refuses_a_changed_geometry():
    scans = _moving_robot(3)
    scans.append(Scan(np.ones(100), A0, INC, 0.05, 20.0, stamp=9.0))
    with pytest.raises(ValueError, match="scans: the scan at stamp 9.000000 has 100 beams"):
        find_self_mask(scans)


def test_intervals_hold_in_any_angle_convention():
    a = np.radians(np.array([-180.0, -175.0, 175.0, 179.0, 0.0]))
    want = [True, True, True, True, False]
    assert beams_in_intervals(a, [(170.0, 190.0)]).tolist() == want
    assert beams_in_intervals(a, [(-190.0, -170.0)]).tolist() == want


def test_self_mask_reads_body_returns_as_no_return_and_counts_only_valid_ones():
    scan = _moving_robot(1)[0]
    r = scan.ranges.copy()
    r[3] = np.inf  # already no return: not counted
    scan = scan.replace(ranges=r)
    mask = SelfMask({"/front": [(-135.25, -129.75)]})
    out, n = mask.apply("/front", scan)
    assert n == 10 and not out.valid[:11].any() and np.isnan(np.delete(out.ranges[:11], 3)).all()
    assert np.array_equal(out.ranges[11:], scan.ranges[11:])
    assert mask.apply("/other", scan) == (scan, 0)


def test_footprint_needs_the_mount_and_masks_returns_inside_the_robot():
    scan = _moving_robot(1)[0]
    square = ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5))
    mask = SelfMask({}, square)
    with pytest.raises(ValueError, match="needs the laser's mount"):
        mask.apply("/front", scan)
    out, n = mask.apply("/front", scan, mount=(0.0, 0.0, 0.0))
    near = scan.valid & (scan.ranges < 0.5)  # inside the square whatever the angle
    assert n == near.sum() and np.isnan(out.ranges[near]).all()


def _write(path, scans, topic="/front"):
    with McapLogWriter(path) as w:
        for s in scans:
            w.write_scan(topic, s)
    return path


def test_cli_prints_a_lasers_snippet_the_pipeline_config_accepts(tmp_path, capsys):
    log = _write(tmp_path / "drive.mcap", _moving_robot(40))
    assert self_mask_main([str(log), "-q"]) == 0
    text = capsys.readouterr().out
    assert "/front: 11 beams near and steady in 40 scans" in text
    (tmp_path / "fusion.yaml").write_text(text)
    cfg = load_fusion_config(tmp_path / "fusion.yaml")
    assert cfg.lasers[0].mask_deg == ((-135.25, -129.75),)


def test_cli_names_a_missing_topic_and_a_missing_file(tmp_path, capsys):
    log = _write(tmp_path / "drive.mcap", _moving_robot(3))
    assert self_mask_main([str(log), "--topics", "/nope", "-q"]) == 2
    assert "no topic /nope" in capsys.readouterr().err
    assert self_mask_main([str(tmp_path / "none.mcap"), "-q"]) == 2
    assert "none.mcap" in capsys.readouterr().err


def test_negatives_with_a_fusion_config_detect_on_the_masked_scans(tmp_path):
    scans = _moving_robot(6)
    log = _write(tmp_path / "empty.mcap", scans)
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    cfg = tmp_path / "fusion.yaml"
    cfg.write_text("lasers:\n  - {topic: /front, mask_deg: [[-135.25, -129.75]]}\n")
    out = tmp_path / "o"
    assert eval_main(["negatives", "--data", str(log), "--model", str(ckpt), "--out", str(out),
                      "--threshold", "0.0", "--fusion-config", str(cfg), "-q"]) == 0
    res = json.loads((out / "negatives.json").read_text())
    got = res["topics"]["/front"]
    back = list(McapLog(log).scans("/front"))
    assert got["self_masked_returns"] == sum(int(s.valid[:11].sum()) for s in back)
    det = Detector.load(ckpt)
    mask = SelfMask({"/front": [(-135.25, -129.75)]})
    dets = det.detect_batch([mask.apply("/front", s)[0] for s in back])
    for c in det.classes:
        want = sum(d.cls == c for ds in dets for d in ds) / len(back)
        assert got["per_scan_at_threshold"][c] == pytest.approx(want)
    assert res["fusion_config"] == str(cfg)


def test_negatives_take_a_footprints_mounts_from_the_logs_tf_static(tmp_path):
    scans = _moving_robot(4)
    log = tmp_path / "empty.mcap"
    with McapLogWriter(log) as w:
        w.write_tf(0.5, "base_link", "laser", 0.1, 0.0, 0.0, static=True)
        for s in scans:
            w.write_scan("/front", s)
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    cfg = tmp_path / "fusion.yaml"  # no lasers listed: mounts from /tf_static, as drow-run
    cfg.write_text("footprint: [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]\n")
    out = tmp_path / "o"
    assert eval_main(["negatives", "--data", str(log), "--model", str(ckpt), "--out", str(out),
                      "--fusion-config", str(cfg), "-q"]) == 0
    got = json.loads((out / "negatives.json").read_text())["topics"]["/front"]
    # the body at 0.2 m (beams 0-9) lies inside the square seen from 0.1 m ahead of the base
    assert got["self_masked_returns"] >= 10 * len(scans)
