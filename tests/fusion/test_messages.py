"""fusion.messages: tracks and detections as ROS 2 messages, written to MCAP and read back.

Every message goes through `McapLogWriter` (the installed Jazzy schemas, CDR) and
`McapLog.messages()`, and clouds are decoded here independently, with a NumPy dtype built from
the message's own field list, so a wrong offset, datatype or value fails.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import dataclass, field

import numpy as np
import pytest

from drow_detect.data.mcap_io import McapLog, McapLogWriter
from drow_track.types import Track, TrackStatus
from fusion import messages as fm

CLASSES = ("wheelchair", "walker", "person")
SIZES = {"wheelchair": 0.6, "walker": 0.4, "person": 0.3}
STAMP = 1_700_000_123.25

# PointField datatype -> NumPy type, written out here (not taken from fusion.messages)
NUMPY_OF = {1: "i1", 2: "u1", 3: "<i2", 4: "<u2", 5: "<i4", 6: "<u4", 7: "<f4", 8: "<f8"}
EXPECTED_TRACK_FIELDS = (
    [(n, 7) for n in ("x", "y", "z", "vx", "vy", "cov_xx", "cov_xy", "cov_yy",
                      "cov_vxvx", "cov_vxvy", "cov_vyvy",
                      "p_wheelchair", "p_walker", "p_person",
                      "confidence", "time_since_seen", "size")]
    + [("id", 5), ("status", 2), ("age", 6)])


@dataclass(frozen=True)
class FakeDetection:
    """The attributes of drow_detect.detector.Detection (not imported: it pulls in torch)."""

    x: float
    y: float
    score: float
    cls: str | None
    probs: dict[str, float] = field(default_factory=dict)


def make_track(tid: int, status: TrackStatus, state, probs, *, cov=None, confidence=0.8,
               age=5, last_seen=STAMP - 0.25) -> Track:
    cov = np.diag([0.04, 0.05, 0.3, 0.4]) if cov is None else np.asarray(cov, dtype=float)
    return Track(tid, status, np.asarray(state, dtype=float), cov, dict(probs), confidence,
                 age, hits=age - 1, misses=1, last_seen=last_seen)


KNOWN_COV = np.array([[0.11, 0.012, 0.013, 0.014],
                      [0.012, 0.22, 0.023, 0.024],
                      [0.013, 0.023, 0.33, -0.034],
                      [0.014, 0.024, -0.034, 0.44]])


@pytest.fixture
def tracks() -> list[Track]:
    return [
        make_track(7, TrackStatus.CONFIRMED, [1.5, -2.0, 0.8, 0.6],
                   {"wheelchair": 0.7, "walker": 0.2, "person": 0.1}, cov=KNOWN_COV,
                   confidence=0.9, age=42, last_seen=STAMP - 0.077),
        # walker listed first in the dict, person the argmax: the argmax decides, not the order
        make_track(-3, TrackStatus.TENTATIVE, [0.0, 3.0, 0.01, -0.02],
                   {"walker": 0.3, "person": 0.6, "wheelchair": 0.1}, confidence=0.3, age=2,
                   last_seen=STAMP),
        make_track(12, TrackStatus.COASTING, [-4.0, 0.5, -0.5, 0.0],
                   {"wheelchair": 0.05, "walker": 0.9}, confidence=0.55, age=300,
                   last_seen=STAMP - 1.5),
    ]


def roundtrip(tmp_path, type_name: str, msg: dict):
    """Write one message to an MCAP file and return it decoded by McapLog."""
    path = tmp_path / "out.mcap"
    with McapLogWriter(path) as w:
        w.write("/topic", type_name, msg, STAMP)
    got = list(McapLog(path).messages(["/topic"]))
    assert len(got) == 1
    return got[0][2]


def independent_decode(msg) -> np.ndarray:
    """The cloud's points, decoded with a dtype built from the message's own fields."""
    assert not msg.is_bigendian
    dtype = np.dtype({"names": [f.name for f in msg.fields],
                      "formats": [NUMPY_OF[f.datatype] for f in msg.fields],
                      "offsets": [f.offset for f in msg.fields], "itemsize": msg.point_step})
    return np.frombuffer(bytes(msg.data), dtype=dtype, count=msg.width)


def f32(v: float) -> float:
    return float(np.float32(v))


# -- tracks cloud ----------------------------------------------------------------------------

def test_tracks_cloud_layout(tmp_path, tracks):
    msg = roundtrip(tmp_path, fm.POINT_CLOUD2, fm.tracks_cloud(STAMP, "odom", tracks, CLASSES,
                                                                SIZES))
    assert msg.header.frame_id == "odom"
    # within 1 us: ros_convert.stamp_to_ros rounds stamp * 1e9 in float64 (256 ns steps here)
    assert msg.header.stamp.sec == 1_700_000_123
    assert abs(msg.header.stamp.nanosec - 250_000_000) < 1000
    assert [(f.name, f.datatype) for f in msg.fields] == EXPECTED_TRACK_FIELDS
    assert all(f.count == 1 for f in msg.fields)
    assert (msg.height, msg.width) == (1, 3)
    assert msg.is_dense and not msg.is_bigendian
    sizes = {1: 1, 2: 1, 5: 4, 6: 4, 7: 4}
    ends = 0
    for f in msg.fields:  # in order, no overlap, aligned to its own size, inside the point
        assert f.offset >= ends and f.offset % sizes[f.datatype] == 0, f.name
        ends = f.offset + sizes[f.datatype]
    assert ends <= msg.point_step and msg.point_step % 4 == 0
    assert msg.row_step == msg.point_step * msg.width
    assert len(msg.data) == msg.row_step
    assert msg.point_step == fm.tracks_dtype(CLASSES).itemsize


def test_tracks_cloud_values(tmp_path, tracks):
    msg = roundtrip(tmp_path, fm.POINT_CLOUD2, fm.tracks_cloud(STAMP, "odom", tracks, CLASSES,
                                                                SIZES))
    pts = independent_decode(msg)
    assert pts["id"].tolist() == [7, -3, 12]
    assert pts["status"].tolist() == [1, 0, 2]
    assert pts["age"].tolist() == [42, 2, 300]
    for p, t in zip(pts, tracks):
        for name, v in zip(("x", "y", "vx", "vy"), t.state):
            assert p[name] == f32(v), name
        assert p["z"] == 0.0
        assert p["confidence"] == f32(t.confidence)
        for c in CLASSES:
            assert p[f"p_{c}"] == f32(t.class_probs.get(c, 0.0)), c
        assert p["time_since_seen"] == pytest.approx(STAMP - t.last_seen, abs=1e-6)
    first = pts[0]
    for name, v in {"cov_xx": 0.11, "cov_xy": 0.012, "cov_yy": 0.22, "cov_vxvx": 0.33,
                    "cov_vxvy": -0.034, "cov_vyvy": 0.44}.items():
        assert first[name] == f32(v), name
    # size: the radius of the argmax class (wheelchair, person, walker)
    assert pts["size"].tolist() == [f32(0.6), f32(0.3), f32(0.4)]
    assert pts["time_since_seen"][1] == 0.0


def test_tracks_from_cloud_round_trip(tmp_path, tracks):
    sent = fm.tracks_cloud(STAMP, "odom", tracks, CLASSES, SIZES)
    for msg in (roundtrip(tmp_path, fm.POINT_CLOUD2, sent), sent):  # decoded object and dict
        got = fm.tracks_from_cloud(msg)
        assert [d["id"] for d in got] == [7, -3, 12]
        assert [d["status"] for d in got] == [TrackStatus.CONFIRMED, TrackStatus.TENTATIVE,
                                              TrackStatus.COASTING]
        for d, t in zip(got, tracks):
            assert [d["x"], d["y"], d["vx"], d["vy"]] == pytest.approx(t.state, abs=1e-6)
            assert d["cov_xx"] == pytest.approx(t.covariance[0, 0], abs=1e-7)
            assert d["cov_vxvy"] == pytest.approx(t.covariance[2, 3], abs=1e-7)
            assert d["age"] == t.age
            assert d["class_probs"] == pytest.approx({c: t.class_probs.get(c, 0.0)
                                                      for c in CLASSES}, abs=1e-7)
        assert [d["size"] for d in got] == pytest.approx([0.6, 0.3, 0.4], abs=1e-7)


@pytest.mark.parametrize("missing", ["x", "vy", "cov_xy", "time_since_seen", "id", "status",
                                     "age"])
def test_tracks_from_cloud_refuses_missing_field(tracks, missing):
    msg = fm.tracks_cloud(STAMP, "odom", tracks, CLASSES, SIZES)
    msg["fields"] = [f for f in msg["fields"] if f["name"] != missing]
    with pytest.raises(ValueError, match=f"'{missing}'"):
        fm.tracks_from_cloud(msg)


@pytest.mark.parametrize("name, datatype", [("id", 6), ("x", 8), ("status", 6)])
def test_tracks_from_cloud_refuses_wrong_datatype(tracks, name, datatype):
    msg = fm.tracks_cloud(STAMP, "odom", tracks, CLASSES, SIZES)
    for f in msg["fields"]:
        if f["name"] == name:
            f["datatype"] = datatype
    with pytest.raises(ValueError, match=f"'{name}'"):
        fm.tracks_from_cloud(msg)


def test_tracks_from_cloud_refuses_short_data(tracks):
    msg = fm.tracks_cloud(STAMP, "odom", tracks, CLASSES, SIZES)
    msg["data"] = msg["data"][:-1]
    with pytest.raises(ValueError, match="bytes"):
        fm.tracks_from_cloud(msg)


def test_empty_tracks_cloud(tmp_path):
    msg = roundtrip(tmp_path, fm.POINT_CLOUD2, fm.tracks_cloud(STAMP, "odom", [], CLASSES, SIZES))
    assert (msg.height, msg.width, msg.row_step) == (1, 0, 0)
    assert len(msg.data) == 0
    assert [(f.name, f.datatype) for f in msg.fields] == EXPECTED_TRACK_FIELDS
    assert msg.point_step == fm.tracks_dtype(CLASSES).itemsize
    assert fm.tracks_from_cloud(msg) == []


def test_tracks_cloud_class_fields_follow_classes():
    t = make_track(1, TrackStatus.CONFIRMED, [0, 0, 0, 0], {"walker": 0.8, "wheelchair": 0.2})
    msg = fm.tracks_cloud(0.0, "odom", [t], ("walker", "wheelchair"), SIZES)
    names = [f["name"] for f in msg["fields"]]
    assert [n for n in names if n.startswith("p_")] == ["p_walker", "p_wheelchair"]


def test_tracks_cloud_refuses_class_without_size():
    t = make_track(1, TrackStatus.CONFIRMED, [0, 0, 0, 0], {"person": 0.9})
    with pytest.raises(ValueError, match="person"):
        fm.tracks_cloud(0.0, "odom", [t], CLASSES, {"wheelchair": 0.6})


def test_unknown_last_seen_is_nan():
    t = make_track(1, TrackStatus.CONFIRMED, [0, 0, 0, 0], {"person": 0.9}, last_seen=math.nan)
    assert math.isnan(fm.tracks_from_cloud(
        fm.tracks_cloud(1.0, "odom", [t], CLASSES, SIZES))[0]["time_since_seen"])


# -- pose array ------------------------------------------------------------------------------

def test_pose_array_orientation_along_velocity(tmp_path, tracks):
    msg = roundtrip(tmp_path, fm.POSE_ARRAY, fm.tracks_pose_array(STAMP, "odom", tracks))
    assert msg.header.frame_id == "odom" and len(msg.poses) == 3
    for pose, t in zip(msg.poses, tracks):
        assert (pose.position.x, pose.position.y, pose.position.z) == (t.state[0], t.state[1],
                                                                        0.0)
    q = msg.poses[0].orientation  # (0.8, 0.6): yaw = atan2(0.6, 0.8)
    yaw = math.atan2(0.6, 0.8)
    assert (q.x, q.y) == (0.0, 0.0)
    assert (q.z, q.w) == pytest.approx((math.sin(yaw / 2), math.cos(yaw / 2)))
    q = msg.poses[2].orientation  # moving along -x: yaw = pi
    assert abs(q.z) == pytest.approx(1.0) and q.w == pytest.approx(0.0, abs=1e-12)
    q = msg.poses[1].orientation  # 0.022 m/s: below MIN_SPEED, identity
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)


# -- markers ---------------------------------------------------------------------------------

def markers_by_ns(msg) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in msg.markers[1:]:
        out.setdefault(m.ns, []).append(m)
    return out


def test_markers_structure(tmp_path, tracks):
    msg = roundtrip(tmp_path, fm.MARKER_ARRAY,
                    fm.tracks_markers(STAMP, "odom", tracks, CLASSES, SIZES))
    assert msg.markers[0].action == 3  # DELETEALL
    assert len(msg.markers) == 1 + 3 * len(tracks)
    ids = [m.id for m in msg.markers]
    assert len(set(ids)) == len(ids)
    by_ns = markers_by_ns(msg)
    assert sorted(by_ns) == ["labels", "tracks", "velocity"]
    assert [m.type for m in by_ns["tracks"]] == [3] * 3      # CYLINDER
    assert [m.type for m in by_ns["labels"]] == [9] * 3      # TEXT_VIEW_FACING
    assert [m.type for m in by_ns["velocity"]] == [0] * 3    # ARROW
    for m in msg.markers[1:]:
        assert m.action == 0 and m.header.frame_id == "odom"
        assert (m.lifetime.sec, m.lifetime.nanosec) == (0, 0)


def test_markers_geometry_and_colour(tmp_path, tracks):
    msg = roundtrip(tmp_path, fm.MARKER_ARRAY,
                    fm.tracks_markers(STAMP, "odom", tracks, CLASSES, SIZES))
    by_ns = markers_by_ns(msg)
    argmax = ["wheelchair", "person", "walker"]
    for cyl, label, arrow, t, cls in zip(by_ns["tracks"], by_ns["labels"], by_ns["velocity"],
                                         tracks, argmax):
        x, y, vx, vy = t.state
        start, end = arrow.points
        assert (start.x, start.y) == pytest.approx((x, y))
        assert (end.x, end.y) == pytest.approx((x + vx, y + vy))
        assert end.z == start.z
        assert (cyl.pose.position.x, cyl.pose.position.y) == pytest.approx((x, y))
        assert cyl.scale.x == cyl.scale.y == pytest.approx(2 * SIZES[cls])
        rgb = fm.DEFAULT_COLOURS[cls]
        for m in (cyl, label, arrow):
            assert (m.color.r, m.color.g, m.color.b) == pytest.approx(rgb), (m.ns, cls)
        assert cyl.color.a == pytest.approx(max(fm.MIN_ALPHA, t.confidence))
        assert label.text.split()[:2] == [str(t.id), cls]
        assert float(label.text.split()[2]) == pytest.approx(t.class_probs[cls], abs=0.005)
        assert label.pose.position.z > cyl.scale.z
    # person taller than the others
    assert by_ns["tracks"][1].scale.z > by_ns["tracks"][0].scale.z


def test_marker_ids_stable_per_track(tracks):
    a = fm.tracks_markers(STAMP, "odom", tracks, CLASSES, SIZES)["markers"]
    b = fm.tracks_markers(STAMP + 0.1, "odom", tracks[::-1], CLASSES, SIZES)["markers"]
    key = {(m["ns"], m["id"]) for m in a[1:]}
    assert key == {(m["ns"], m["id"]) for m in b[1:]}
    ids = [fm.marker_id(i, k) for i in range(-50, 51) for k in range(3)]
    assert len(set(ids)) == len(ids) and min(ids) > 0  # 0: the DELETEALL marker


def test_marker_colour_override(tracks):
    msg = fm.tracks_markers(STAMP, "odom", tracks[:1], CLASSES, SIZES,
                            colours={"wheelchair": (1.0, 0.0, 1.0)})
    c = msg["markers"][1]["color"]
    assert (c["r"], c["g"], c["b"]) == (1.0, 0.0, 1.0)


# -- detections ------------------------------------------------------------------------------

def test_detections_cloud(tmp_path):
    dets = [FakeDetection(1.0, 2.0, 0.9, "walker", {"wheelchair": 0.1, "walker": 0.8}),
            FakeDetection(-0.5, 4.0, 0.4, "wheelchair", {"wheelchair": 0.6, "walker": 0.3,
                                                         "person": 0.1}),
            FakeDetection(3.0, -1.0, 0.7, None, {"person": 0.7, "walker": 0.2})]
    msg = roundtrip(tmp_path, fm.POINT_CLOUD2, fm.detections_cloud(STAMP, "laser_front", dets,
                                                                   CLASSES))
    assert msg.header.frame_id == "laser_front"
    assert [(f.name, f.datatype) for f in msg.fields] == (
        [(n, 7) for n in ("x", "y", "z", "score", "p_wheelchair", "p_walker", "p_person")]
        + [("class", 2)])
    assert msg.width == 3 and msg.row_step == msg.point_step * 3 and msg.is_dense
    pts = independent_decode(msg)
    assert pts["class"].tolist() == [1, 0, 2]  # walker, wheelchair, argmax (person)
    for p, d in zip(pts, dets):
        assert (p["x"], p["y"], p["z"], p["score"]) == (f32(d.x), f32(d.y), 0.0, f32(d.score))
        for c in CLASSES:
            assert p[f"p_{c}"] == f32(d.probs.get(c, 0.0))


def test_detections_cloud_empty_and_unknown_class(tmp_path):
    msg = roundtrip(tmp_path, fm.POINT_CLOUD2, fm.detections_cloud(STAMP, "laser", [], CLASSES))
    assert msg.width == 0 and len(msg.data) == 0
    with pytest.raises(ValueError, match="dog"):
        fm.detections_cloud(STAMP, "laser", [FakeDetection(0, 1, 0.5, "dog")], CLASSES)


# -- diagnostics -----------------------------------------------------------------------------

def test_diagnostics(tmp_path):
    values = {"scan_rate_hz": 12.987, "dropped_scans": 3, "tracker_resets": 0,
              "mode": "replay", "latency_s": math.nan, "ok": True}
    msg = roundtrip(tmp_path, fm.DIAGNOSTIC_ARRAY,
                    fm.diagnostics(STAMP, "drow_fusion", "laser_front", values, level=1,
                                   message="scans dropped"))
    assert len(msg.status) == 1
    s = msg.status[0]
    assert (s.name, s.hardware_id, s.message) == ("drow_fusion", "laser_front", "scans dropped")
    assert s.level in (1, b"\x01")
    got = {kv.key: kv.value for kv in s.values}
    assert list(got) == list(values)
    assert got == {"scan_rate_hz": "12.987", "dropped_scans": "3", "tracker_resets": "0",
                   "mode": "replay", "latency_s": "nan", "ok": "true"}
    assert float(got["scan_rate_hz"]) == 12.987
    assert fm.format_value(np.float64(0.1)) == "0.1"
    with pytest.raises(ValueError, match="level"):
        fm.diagnostics(STAMP, "n", "h", {}, level=4)


# -- independence from torch -----------------------------------------------------------------

def test_encoders_do_not_import_torch():
    code = "import sys, fusion.messages; sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
