"""The four real recordings of ../shared/realdata read with the counts and geometry of its README."""

import math

import numpy as np
import pytest

from drow_detect.data.mcap_io import McapLog

EXPECTED = {
    "mir_two_scanners.mcap": {
        "scans": {"front_laser_link": 737, "back_laser_link": 737}, "other": {"/tf": 2399},
        "beams": 541, "angle_min": 135.0, "inc": -0.5, "range_max": 29.0},
    "leigh_empty_room.mcap": {
        "scans": {"/left_scan": 435, "/rear_scan": 435, "/right_scan": 434}, "other": {},
        "beams": 768, "angle_min": -135.0, "inc": 0.3516, "range_max": 11.0},
    "leigh_people_walking.mcap": {
        "scans": {"/scan": 1265}, "other": {}, "beams": 512, "angle_min": -90.0, "inc": 0.3516,
        "range_max": 5.6},
    "carmen_corridor_2008.mcap": {
        "scans": {"/RAWLASER1": 1563, "/ROBOTLASER1": 370}, "other": {"/ODOM": 401, "/tf": 401},
        "beams": 361, "angle_min": -90.0, "inc": 0.5, "range_max": 81.9},
}


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_real_file_topics_counts_geometry(realdata, name):
    exp = EXPECTED[name]
    log = McapLog(realdata / name)
    topics = log.topics()
    assert {t: i.count for t, i in topics.items()} == {**exp["scans"], **exp["other"]}
    assert sorted(log.scan_topics()) == sorted(exp["scans"])
    for topic, count in exp["scans"].items():
        n, last_stamp, invalid = 0, -math.inf, 0
        for s in log.scans(topic):
            assert s.n_beams == exp["beams"]
            assert s.stamp >= last_stamp - 1.0  # stamps are real, roughly increasing
            last_stamp = s.stamp
            invalid += int((~s.valid).sum())
            n += 1
        assert n == count
        assert math.degrees(s.angle_increment) == pytest.approx(exp["inc"], abs=1e-3)
        assert s.range_max == pytest.approx(exp["range_max"], rel=1e-6)
        if topic != "/ROBOTLASER1":  # its angle_min is -89.75 deg in the file
            assert math.degrees(s.angle_min) == pytest.approx(exp["angle_min"], abs=0.01)
        if name.startswith("leigh"):
            assert invalid > 0  # these files carry 0/NaN/inf returns


def test_mir_negative_increment_points_cover_the_front(realdata):
    log = McapLog(realdata / "mir_two_scanners.mcap")
    s = next(log.scans("front_laser_link"))
    assert s.angles[0] == pytest.approx(math.radians(135), abs=1e-6)
    assert s.angles[-1] == pytest.approx(math.radians(-135), abs=1e-6)
    pts = s.points()
    assert np.isfinite(pts).all() and len(pts) > 400


def test_corridor_odometry_and_tf_agree(realdata):
    log = McapLog(realdata / "carmen_corridor_2008.mcap")
    odom = list(log.odometry("/ODOM"))
    tf = [t for t in log.transforms() if t.parent == "odom" and t.child == "base_link"]
    assert len(odom) == len(tf) == 401
    assert odom[0].x == pytest.approx(3.64207) and odom[0].y == pytest.approx(-21.093501)
    np.testing.assert_allclose([o.phi for o in odom], [t.phi for t in tf], atol=1e-9)
    assert all(a.stamp < b.stamp for a, b in zip(odom, odom[1:]))


def test_a_temporal_model_runs_along_the_corridor_log_with_its_odometry(realdata, tmp_path, caplog):
    """Real odometry (/ODOM, 401 messages for 1563 scans) interpolated at every scan's stamp:
    every scan gets its past, and the history never restarts on this continuous drive."""
    import json

    from drow_detect.checkpoint import save_checkpoint
    from drow_detect.config import DetectorConfig, TemporalConfig
    from drow_detect.detect_cli import main
    from tests.detect.test_temporal import random_temporal_net

    ckpt = save_checkpoint(tmp_path / "t.pt", random_temporal_net(5),
                           DetectorConfig(temporal=TemporalConfig(scans=5)))
    out = tmp_path / "dets.jsonl"
    with caplog.at_level("WARNING", logger="drow_detect.temporal"):
        assert main([str(realdata / "carmen_corridor_2008.mcap"), "--out", str(out), "--model",
                     str(ckpt), "--topic", "/RAWLASER1", "--max-scans", "300"]) == 0
    lines = [json.loads(x) for x in out.read_text().splitlines()]
    assert len(lines) == 300 and all(ln["frame_id"] for ln in lines)
    assert "history restarts" not in caplog.text
