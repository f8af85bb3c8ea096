import math

import numpy as np
import pytest

from drow_detect.data.ground_truth import Annotations, GtFrame, GtObject
from drow_detect.data.mcap_io import McapLog, McapLogWriter, McapReadError
from drow_detect.data.ros_msgdefs import message_definition
from drow_detect.scan import Scan


def _scan(i, n=30):
    r = np.linspace(1.0, 5.0, n)
    r[3], r[5], r[7] = np.nan, np.inf, 0.0
    return Scan(r + i, math.radians(135), math.radians(-2.0), 0.05, 29.0,
                stamp=1669045981.25 + i * 0.08, frame_id="front_laser_link", seq=i)


def _write_log(path, n=40, chunk_size=4096):
    gts, anns = [], []
    with McapLogWriter(path, chunk_size=chunk_size) as w:
        w.write_tf(_scan(0).stamp, "base_link", "laser", 0.3, 0.0, 0.0, static=True)
        for i in range(n):
            s = _scan(i)
            w.write_scan("/scan", s)
            w.write_odometry("/odom", s.stamp, 0.1 * i, -0.05 * i, 0.02 * i, vx=0.5, wz=0.1)
            w.write_tf(s.stamp, "odom", "base_link", 0.1 * i, -0.05 * i, 0.02 * i)
            objs = (GtObject(4, "walker", 1.0 + i, 2.0, 0.4, -0.1), GtObject(9, "person", -1, 0))
            hidden = (GtObject(5, "person", 3.0, -1.0, 0.2, 0.0, returns=i % 5),) if i % 2 else ()
            gt = GtFrame(i, s.stamp, objs if i % 3 else (), hidden)
            w.write_ground_truth(s.stamp, "laser", gt)
            gts.append(gt)
            if i % 5 == 0:
                ann = Annotations.from_objects(i, gt.objects)
                w.write_annotations(s.stamp, "laser", ann)
                anns.append(ann)
    return gts, anns


def test_round_trip_every_message_kind(tmp_path):
    path = tmp_path / "log.mcap"
    gts, anns = _write_log(path)
    log = McapLog(path)
    topics = log.topics()
    assert topics["/scan"].schema == "sensor_msgs/msg/LaserScan" and topics["/scan"].count == 40
    assert topics["/ground_truth/objects"].count == 40
    assert topics["/ground_truth/annotations/walker"].count == 8
    scans = list(log.scans())
    for i, s in enumerate(scans):
        ref = _scan(i)
        assert s.seq == i and s.frame_id == ref.frame_id and s.n_beams == 30
        assert s.stamp == pytest.approx(ref.stamp, abs=1e-6)
        assert s.angle_increment == pytest.approx(ref.angle_increment, rel=1e-6)  # float32
        np.testing.assert_array_equal(s.valid, ref.valid)
        np.testing.assert_allclose(s.ranges[s.valid], ref.ranges[ref.valid], rtol=1e-6)
    odom = list(log.odometry("/odom"))
    assert len(odom) == 40 and odom[7].phi == pytest.approx(0.14) and odom[7].x == pytest.approx(0.7)
    assert odom[7].vx == 0.5 and odom[7].wz == 0.1 and odom[7].child == "base_link"
    tfs = list(log.transforms())
    assert len(tfs) == 41 and tfs[0].parent == "base_link" and tfs[0].x == 0.3
    back = [fr for _, _, fr in log.ground_truth()]
    for a, b in zip(gts, back):
        assert a.seq == b.seq and a.t == pytest.approx(b.t, abs=1e-6)
        assert a.objects == b.objects
    back_anns = list(log.annotations())
    assert [a.seq for _, _, a in back_anns] == [a.seq for a in anns]
    for (_, frame, a), b in zip(back_anns, anns):
        assert frame == "laser"
        assert a == b or all(np.allclose(a.centres[k], b.centres[k]) for k in b.centres)


def test_schemas_are_the_installed_jazzy_definitions():
    text = message_definition("visualization_msgs/msg/MarkerArray")
    assert text.startswith("Marker[] markers\n")
    assert "MSG: visualization_msgs/Marker" in text and "MSG: geometry_msgs/Point" in text
    assert "mesh_use_embedded_materials" in text  # the Jazzy (not ROS 1) Marker
    assert "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id" in text
    with pytest.raises(FileNotFoundError, match="ros-jazzy-nosuch-msgs"):
        message_definition("nosuch_msgs/msg/Thing")


def test_truncated_file_yields_what_was_readable_then_errors(tmp_path):
    path = tmp_path / "log.mcap"
    _write_log(path, n=200)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    log = McapLog(cut)
    got = []
    with pytest.raises(McapReadError, match=r"cut.mcap: (truncated or corrupt after \d+ "
                                            r"messages|no summary section)") as e:
        for s in log.scans("/scan"):
            got.append(s)
    assert 20 < len(got) < 200  # the complete chunks were delivered first
    assert all(s.seq == i for i, s in enumerate(got))
    assert str(cut) in str(e.value)


def test_corrupt_chunk_is_detected(tmp_path):
    path = tmp_path / "log.mcap"
    _write_log(path, n=200)
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = bytes(64)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(McapReadError, match="bad.mcap"):
        for _ in McapLog(bad).scans("/scan"):
            pass


def test_topic_choice(tmp_path, realdata):
    log = McapLog(realdata / "mir_two_scanners.mcap")
    with pytest.raises(ValueError, match="choose a LaserScan topic"):
        next(log.scans())
    with pytest.raises(ValueError, match="no LaserScan topic '/nope'"):
        next(log.scans("/nope"))
    with pytest.raises(FileNotFoundError, match="no such MCAP file"):
        McapLog(tmp_path / "missing.mcap")


def _chunks(path):
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    with open(path, "rb") as f:
        return [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]


def test_every_chunk_the_project_writes_carries_a_crc(tmp_path):
    path = tmp_path / "log.mcap"
    _write_log(path, n=200)
    chunks = _chunks(path)
    assert len(chunks) > 3
    assert all(c.uncompressed_crc != 0 and c.compression == "zstd" for c in chunks)


def test_a_flipped_byte_anywhere_in_a_chunk_is_an_error_naming_the_file(tmp_path):
    path = tmp_path / "log.mcap"
    _write_log(path, n=60)
    data = path.read_bytes()
    payload = _chunks(path)[1].data
    start = data.index(payload)
    rng = np.random.default_rng(0)
    for offset in sorted(rng.choice(len(payload), size=12, replace=False)):
        bad = bytearray(data)
        bad[start + offset] ^= 0x10
        bad_path = tmp_path / f"flip{offset}.mcap"
        bad_path.write_bytes(bytes(bad))
        with pytest.raises(McapReadError, match=f"flip{offset}.mcap: truncated or corrupt"):
            for _ in McapLog(bad_path).scans("/scan"):
                pass


def test_records_decode_only_what_is_asked_and_copy_is_byte_for_byte(tmp_path):
    src = tmp_path / "in.mcap"
    _write_log(src)
    recs = list(McapLog(src).records(decode={"/scan"}))
    assert {r.topic for r in recs} >= {"/scan", "/odom"}
    for r in recs:
        assert (r.decoded is not None) == (r.topic == "/scan")
    copy = tmp_path / "copy.mcap"
    with McapLogWriter(copy) as w:
        for r in recs:
            w.copy(r)
        w.write_scan("/extra", _scan(0))  # the ROS 2 writer and raw copies share the file
    a = [(r.topic, r.message.log_time, bytes(r.message.data), r.schema.data)
         for r in McapLog(src).records(decode=False)]
    b = [(r.topic, r.message.log_time, bytes(r.message.data), r.schema.data)
         for r in McapLog(copy).records(decode=False)]
    assert b[:-1] == a and b[-1][0] == "/extra"
    assert [t for t, _, _ in McapLog(copy).messages(["/scan"])] == ["/scan"] * len(
        [r for r in recs if r.topic == "/scan"])


def test_ground_truth_keeps_returns_and_unlabelled_objects_and_refuses_bad_text(tmp_path):
    from types import SimpleNamespace

    from drow_detect.data import ros_convert as rc

    gt = GtFrame(7, 12.5, (GtObject(1, "person", 1.0, 2.0, returns=12), GtObject(2, "walker", 3, 4)),
                 (GtObject(3, "wheelchair", -1.0, 0.5, returns=0), GtObject(4, "person", 5, 6)))
    msg = rc.encode_ground_truth(12.5, "laser", gt)
    assert [m["text"] for m in msg["markers"][1:]] == ["returns 12", "", "unlabelled returns 0",
                                                       "unlabelled"]
    path = tmp_path / "gt.mcap"
    with McapLogWriter(path) as w:
        w.write_ground_truth(12.5, "laser", gt)
    (_, frame_id, back), = McapLog(path).ground_truth()
    assert back == gt and frame_id == "laser"

    def marker(text):
        pt = SimpleNamespace(x=0.0, y=0.0, z=0.0)
        return SimpleNamespace(ns="person", id=1, text=text, points=[pt, pt],
                               pose=SimpleNamespace(position=pt), action=0)
    head = SimpleNamespace(action=rc.MARKER_DELETEALL, id=7,
                           header=SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=0)))
    with pytest.raises(ValueError, match="person/1: text 'returns many'"):
        rc.decode_ground_truth(SimpleNamespace(markers=[head, marker("returns many")]))
