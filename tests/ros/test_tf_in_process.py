"""drow-node's TF intake and drow-play's restamping, in one process (no DDS traffic): the node's
callbacks take duck-typed messages as rclpy gives them."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest
import rclpy

from drow_detect.data.mcap_io import McapLog
from drow_detect.data.ros_convert import encode_scan, quaternion_from_yaw, stamp_to_ros
from drow_detect.scan import Scan
from fusion.ros_messages import to_ros
from fusion.ros_node import DrowNode


def _tf(parent, child, x, y, yaw, stamp=5.0):
    q = quaternion_from_yaw(yaw)
    t = stamp_to_ros(stamp)
    return SimpleNamespace(header=SimpleNamespace(frame_id=parent, stamp=SimpleNamespace(
        sec=t["sec"], nanosec=t["nanosec"])), child_frame_id=child,
        transform=SimpleNamespace(translation=SimpleNamespace(x=x, y=y, z=0.0),
                                  rotation=SimpleNamespace(**q)))


def _scan(stamp, frame="front_laser"):
    r = np.full(450, 6.0)
    return to_ros("sensor_msgs/msg/LaserScan", encode_scan(Scan.drow(r, stamp=stamp,
                                                                     frame_id=frame)))


@pytest.fixture
def node(context):
    from rclpy.parameter import Parameter

    n = DrowNode(context=context, parameter_overrides=[
        Parameter("mounts_from", value="tf"), Parameter("odometry_source", value="tf"),
        Parameter("laser_topics", value=["/front"])])
    from rclpy.lifecycle import TransitionCallbackReturn

    assert n.trigger_configure() == TransitionCallbackReturn.SUCCESS
    yield n
    n._teardown()
    n.destroy_node()


def test_mounts_come_from_the_tree_and_odometry_from_the_odom_edge(node):
    node._on_scan("/front", _scan(5.0))  # its frame is known now, its mount not yet
    assert node._mount_updates == []
    node._on_tf(SimpleNamespace(transforms=[_tf("base_link", "plate", 0.1, 0.0, 0.0),
                                            _tf("plate", "front_laser", 0.2, 0.1, math.pi / 2)]))
    ((topic, pose),) = node._mount_updates
    assert topic == "/front" and pose == pytest.approx((0.3, 0.1, math.pi / 2))
    node._on_tf(SimpleNamespace(transforms=[_tf("odom", "base_link", 1.0, 2.0, 0.5, 5.1)]))
    (stamp, odo), = list(node._odom)
    assert stamp == pytest.approx(5.1) and odo == pytest.approx((1.0, 2.0, 0.5))
    assert len(node._mount_updates) == 1  # the odometry edge is not part of the tree


def test_a_non_finite_transform_is_counted_and_a_changed_mount_followed(node):
    node._on_scan("/front", _scan(5.0))
    node._on_tf(SimpleNamespace(transforms=[_tf("base_link", "front_laser", math.nan, 0, 0)]))
    assert node.counts["tf_refused"] == 1 and node._mount_updates == []
    node._on_tf(SimpleNamespace(transforms=[_tf("base_link", "front_laser", 0.2, 0.0, 0.0)]))
    node._on_tf(SimpleNamespace(transforms=[_tf("base_link", "front_laser", 0.25, 0.0, 0.0)]))
    assert [p[0] for _, p in node._mount_updates] == pytest.approx([0.2, 0.25])
    assert node.counts["mount_changed"] == 1
    # a deactivation drops the queued updates and forgets what was sent: the next scan sends
    # the mount again, so the pipeline of a reactivated node has it
    node._teardown()
    assert node._mount_updates == []
    node._on_scan("/front", _scan(5.2))
    ((_, pose),) = node._mount_updates
    assert pose[0] == pytest.approx(0.25)


def test_restamp_stamps_each_transform_too(tmp_path, monkeypatch):
    import subprocess

    from fusion.play_cli import play
    from tests.ros.conftest import BIN

    pytest.importorskip("tf2_msgs", reason="tf2_msgs is not built: python tools/build_tf2_msgs.py")
    subprocess.run([str(BIN / "drow-sim"), "--out", str(tmp_path), "--split", "test", "--scans", "20",
                    "--seed", "1", "--format", "mcap", "--quiet"], check=True)
    (log,) = sorted(tmp_path.rglob("*.mcap"))
    sent: list = []
    pub = SimpleNamespace(publish=sent.append)
    types = {"/tf": "tf2_msgs/msg/TFMessage"}
    monkeypatch.setattr(rclpy, "ok", lambda: True)  # no context: the publisher is a list
    t0 = time.time()
    assert play(McapLog(log), types, {"/tf": pub}, None, rate=1000.0, restamp=True) == 20
    assert len(sent) == 20 and all(m.transforms for m in sent)
    for m in sent:
        for tr in m.transforms:
            assert t0 - 0.01 <= tr.header.stamp.sec + 1e-9 * tr.header.stamp.nanosec <= time.time()


def test_a_truncated_log_reports_what_was_published_before_the_cut(tmp_path, monkeypatch):
    """drow-play said "(after 0 messages)" after publishing hundreds: a pass's count was lost
    with its error."""
    import numpy as np

    from drow_detect.data.mcap_io import McapLogWriter, McapReadError
    from drow_detect.scan import Scan
    from collections import Counter

    from fusion.play_cli import play

    log = tmp_path / "full.mcap"
    with McapLogWriter(log, chunk_size=20_000) as w:  # small chunks: a cut keeps the first ones
        for k in range(120):
            w.write_scan("/scan", Scan(np.full(450, 3.0), -1.96, 0.0087, stamp=1.0 + 0.08 * k))
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(log.read_bytes()[: log.stat().st_size // 2])
    sent: list = []
    monkeypatch.setattr(rclpy, "ok", lambda: True)  # no context: the publisher is a list
    counted = Counter(messages=5)  # a pass before this one published 5
    with pytest.raises(McapReadError):
        play(McapLog(cut), {"/scan": "sensor_msgs/msg/LaserScan"},
             {"/scan": SimpleNamespace(publish=sent.append)}, None, rate=1e6, sent=counted)
    assert len(sent) > 0 and counted["messages"] == 5 + len(sent)
