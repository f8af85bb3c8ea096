"""In-process checks of the node's parameters (defaults equal config/ros2.yaml) and of the
dict -> rclpy message converter (real rclpy classes, CDR round trip)."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from rclpy.serialization import deserialize_message, serialize_message

from drow_detect.data.ros_convert import encode_scan
from drow_detect.scan import Scan
from fusion import messages as msgs
from fusion.ros_messages import message_class, to_ros
from fusion.ros_node import NODE_NAME, PARAMETERS, fusion_config
from tests.conftest import REPO


def test_defaults_equal_ros2_yaml() -> None:
    shipped = yaml.safe_load((REPO / "config" / "ros2.yaml").read_text())
    params = shipped[NODE_NAME]["ros__parameters"]
    params.pop("use_sim_time")
    assert params == {name: p.default for name, p in PARAMETERS.items()}
    cfg = fusion_config(params)
    assert [x.topic for x in cfg.lasers] == ["/scan"] and cfg.odometry.topic == "/odom"


def test_bad_parameter_is_named() -> None:
    values = {name: p.default for name, p in PARAMETERS.items()}
    with pytest.raises(ValueError, match="laser_mounts"):
        fusion_config({**values, "laser_mounts": [0.0, 0.0]})
    with pytest.raises(ValueError, match="odometry_source"):
        fusion_config({**values, "odometry_source": "gps"})
    with pytest.raises(ValueError, match="mounts_from"):
        fusion_config({**values, "mounts_from": "urdf"})
    with pytest.raises(ValueError, match="base_frame"):
        fusion_config({**values, "mounts_from": "tf", "base_frame": ""})


def test_mounts_and_odometry_from_tf_leave_the_mounts_to_tf() -> None:
    values = {name: p.default for name, p in PARAMETERS.items()}
    cfg = fusion_config({**values, "mounts_from": "tf", "odometry_source": "tf",
                         "laser_topics": ["/front", "/back"], "laser_mounts": [0.0],
                         "base_frame": "base_footprint"})
    assert [x.mount for x in cfg.lasers] == [None, None]  # laser_mounts is not read
    assert cfg.odometry.source == "tf" and cfg.base_frame == "base_footprint"


def test_laser_odometry_is_a_source_the_node_takes() -> None:
    """`odometry_source: scan_match`: fusion.Pipeline then moves odom by the first laser's
    scans (tests/fusion/test_scan_odometry.py)."""
    values = {name: p.default for name, p in PARAMETERS.items()}
    cfg = fusion_config({**values, "odometry_source": "scan_match"})
    assert cfg.odometry.source == "scan_match" and [x.topic for x in cfg.lasers] == ["/scan"]


def _round_trip(type_name: str, fields: dict) -> object:
    """Through CDR and back; a second trip changes nothing (float32 fields are rounded once)."""
    cls = message_class(type_name)
    back = deserialize_message(serialize_message(to_ros(type_name, fields)), cls)
    assert deserialize_message(serialize_message(back), cls) == back
    return back


def test_scan_and_outputs_round_trip() -> None:
    scan = Scan.drow(np.linspace(1.0, 9.0, 450), stamp=12.5)
    back = _round_trip("sensor_msgs/msg/LaserScan", encode_scan(scan))
    again = Scan.from_ros(back)
    np.testing.assert_allclose(again.ranges, scan.ranges, rtol=1e-6)
    assert again.stamp == pytest.approx(12.5)
    cloud = _round_trip(msgs.POINT_CLOUD2, msgs.detections_cloud(12.5, "laser", [], ["walker"]))
    assert [f.name for f in cloud.fields] == ["x", "y", "z", "score", "p_walker", "class"]
    diag = _round_trip(msgs.DIAGNOSTIC_ARRAY, msgs.diagnostics(1.0, "n", "h", {"a": 1}, 1))
    assert diag.status[0].level == b"\x01" and diag.status[0].values[0].value == "1"


def test_wrong_field_is_named() -> None:
    with pytest.raises(ValueError, match="header.stamp.nanoseconds"):
        to_ros(msgs.POSE_ARRAY, {"header": {"stamp": {"sec": 1, "nanoseconds": 0}}})
    with pytest.raises(ImportError, match="no_such_msgs"):
        message_class("no_such_msgs/msg/Nothing")
