"""drow-play --restamp: headers carry the publish time (wall clock), not the log's stamps, and a
scan and the odometry logged with it share one stamp (what benchmarks/node.py relies on)."""

from __future__ import annotations

import statistics
import sys

from tests.ros.conftest import BIN

LISTENER = """
import json, time
import rclpy
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import LaserScan
rclpy.init()
node = rclpy.create_node("test_restamp_listener")
seen = {"/scan": [], "/odom": []}
qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
for topic, cls in (("/scan", LaserScan), ("/odom", Odometry)):
    node.create_subscription(cls, topic, lambda m, t=topic: seen[t].append(
        (m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, time.time())), qos)
end = time.monotonic() + 20.0
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
    last = max((a for v in seen.values() for _, a in v), default=None)
    if last is not None and time.time() - last > 2.0:
        break
print(json.dumps(seen))
rclpy.shutdown()
"""


def test_restamp_gives_publish_times(ros, sim_log) -> None:
    listener = ros.start(sys.executable, "-c", LISTENER)
    play = ros.start(str(BIN / "drow-play"), str(sim_log), "--restamp", "--rate", "4",
                     "--topics", "/scan", "/odom", "--wait-s", "6", "-q")
    _, err = play.communicate(timeout=30)
    assert play.returncode == 0, err
    seen = ros.result(listener, timeout=30)
    scans, odom = seen["/scan"], seen["/odom"]
    # (the listener may join late on a busy machine: the first few messages are not needed)
    assert len(scans) >= 60 and len(odom) >= 60, (len(scans), len(odom))
    # the log's stamps are from 2016; each restamped one is its publish time, just before arrival
    for stamp, arrival in scans + odom:
        assert -0.01 <= arrival - stamp < 0.5, (stamp, arrival)
    stamps = [s for s, _ in scans]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    # the recorded timing is kept: 13 Hz at --rate 4
    step = statistics.median(b - a for a, b in zip(stamps, stamps[1:]))
    assert abs(step - 1 / 52) < 0.25 / 52, step
    # the odometry logged with a scan carries that scan's stamp
    assert len({s for s, _ in odom} & set(stamps)) >= 0.95 * min(len(odom), len(scans))
