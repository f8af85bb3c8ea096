"""`drow-eval negatives`: false positives per scan on a log without objects, per laser topic."""

from __future__ import annotations

import json

import numpy as np

from drow_detect.checkpoint import save_checkpoint
from drow_detect.config import CalibrationConfig, DetectorConfig
from drow_detect.data.mcap_io import McapLogWriter
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from evaluation.cli import main
from tests.detect.helpers import random_net


def _scans(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        r = np.full(300, 5.0) + rng.normal(0, 0.01, 300)
        r[rng.integers(0, 290, 4)[:, None] + np.arange(6)] = rng.uniform(1.0, 4.0, (4, 1))
        out.append(Scan(r, -2.0, 4.0 / 299, 0.05, 20.0, stamp=10.0 + 0.1 * i, frame_id="l", seq=i))
    return out


def test_counts_equal_the_detectors_own_per_topic(tmp_path):
    det = Detector.load(save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig()))
    cut = 0.3
    det = det.with_calibration(CalibrationConfig(thresholds={"person": 0.9}))
    ckpt = save_checkpoint(tmp_path / "t.pt", det.model, det.config)
    log = tmp_path / "empty.mcap"
    scans = {"/a": _scans(7, 0), "/b": _scans(5, 1)}
    with McapLogWriter(log) as w:
        for topic, ss in scans.items():
            for s in ss:
                w.write_scan(topic, s)
    assert main(["negatives", "--data", str(log), "--model", str(ckpt), "--out", str(tmp_path / "o"),
                 "--threshold", str(cut), "-q"]) == 0
    res = json.loads((tmp_path / "o" / "negatives.json").read_text())
    assert (tmp_path / "o" / "negatives.png").is_file()
    for topic, ss in scans.items():
        from drow_detect.data.mcap_io import McapLog
        back = list(McapLog(log).scans(topic))
        dets = det.detect_batch(back)
        got = res["topics"][topic]
        assert got["scans"] == len(ss)
        for c in det.classes:
            want = sum(d.cls == c and d.score >= cut for ds in dets for d in ds) / len(ss)
            assert got["per_scan_at_threshold"][c] == want
            want_op = sum(d.cls == c and d.score >= (0.9 if c == "person" else 0.0)
                          for ds in dets for d in ds) / len(ss)
            assert got["per_scan_at_operating"][c] == want_op
    assert sum(sum(v["per_scan_at_threshold"].values()) for v in res["topics"].values()) > 0


def test_the_worst_false_positives_are_the_highest_scores_with_their_scan_points(tmp_path):
    from evaluation.negatives import FalsePositive, count_detections, keep_worst

    det = Detector.load(save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig()))
    log = tmp_path / "empty.mcap"
    with McapLogWriter(log) as w:
        for s in _scans(6, 2):
            w.write_scan("/a", s)
    worst: list = []
    count_detections(det, log, "/a", 0.5, worst=worst, keep=5)
    from drow_detect.data.mcap_io import McapLog
    scans = list(McapLog(log).scans("/a"))
    everything = sorted((d.score for ds in det.detect_batch(scans) for d in ds), reverse=True)
    assert len(everything) > 5
    assert sorted((fp.score for fp in worst), reverse=True) == everything[:5]
    for fp in worst:  # each crop: its own scan's points within 1.2 m (x and y) of it
        pts = scans[fp.scan_index].points()
        want = pts[np.all(np.abs(pts - [fp.x, fp.y]) <= 1.2, axis=1)]
        np.testing.assert_array_equal(fp.points, want)
    heap: list = []
    for s in (0.3, 0.9, 0.1, 0.7):  # keep_worst by hand
        keep_worst(heap, FalsePositive(s, "/a", 0, 0.0, 0.0, "person", np.zeros((0, 2))), 2)
    assert sorted(fp.score for fp in heap) == [0.7, 0.9]
    # the command draws them
    assert main(["negatives", "--data", str(log), "--model", str(tmp_path / "m.pt"), "--out",
                 str(tmp_path / "o"), "-q"]) == 0
    assert (tmp_path / "o" / "negatives_worst.png").stat().st_size > 10_000


def test_a_topic_the_log_lacks_is_named_with_the_topics_it_has(tmp_path, capsys):
    ckpt = save_checkpoint(tmp_path / "m.pt", random_net(3), DetectorConfig())
    log = tmp_path / "empty.mcap"
    with McapLogWriter(log) as w:
        for s in _scans(3, 0):
            w.write_scan("/left_scan", s)
    for wrong in ("/scan", "left_scan"):  # another name; the leading slash left out
        assert main(["negatives", "--data", str(log), "--model", str(ckpt), "--topics", wrong,
                     "--out", str(tmp_path / "o"), "-q"]) == 2
        err = capsys.readouterr().err
        assert f"no LaserScan topic '{wrong}'" in err and "['/left_scan']" in err
        assert "Traceback" not in err
