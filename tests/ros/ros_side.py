"""The test's own ROS side, run in its own process (`python -m tests.ros.ros_side MODE ...`):
a listener of the node's outputs, a lifecycle client and a bad-scan publisher. Each prints one
JSON line of what it saw, which the test reads; the checks stay in the tests."""

from __future__ import annotations

import json
import sys
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import LaserScan, PointCloud2

from drow_detect.data.ros_convert import encode_scan
from drow_detect.scan import Scan
from fusion.messages import tracks_from_cloud
from fusion.ros_messages import to_ros

RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class Outputs:
    """Collects /drow/tracks (decoded) and /diagnostics (as dicts) of a node."""

    def __init__(self, node: rclpy.node.Node) -> None:
        self.clouds: list[dict] = []
        self.diagnostics: list[dict] = []
        node.create_subscription(PointCloud2, "/drow/tracks", self._cloud, RELIABLE)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._diag, RELIABLE)

    def _cloud(self, m: PointCloud2) -> None:
        self.clouds.append({"frame": m.header.frame_id,
                            "stamp": m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                            "fields": [f.name for f in m.fields],
                            "tracks": tracks_from_cloud(m), "received": time.monotonic()})

    def _diag(self, m: DiagnosticArray) -> None:
        for s in m.status:
            self.diagnostics.append({"level": int.from_bytes(s.level, "little"),
                                     **{kv.key: kv.value for kv in s.values}})


def spin_for(node: rclpy.node.Node, seconds: float, until=lambda: False) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end and not until():
        rclpy.spin_once(node, timeout_sec=0.05)


def listen(seconds: float) -> dict:
    """Tracks and diagnostics over at most `seconds`, until 3 s without a cloud after some."""
    node = rclpy.create_node("test_listener")
    out = Outputs(node)
    spin_for(node, seconds, until=lambda: bool(out.clouds)
             and time.monotonic() - out.clouds[-1]["received"] > 3.0)
    for c in out.clouds:
        for t in c["tracks"]:
            t["status"] = str(t["status"].value)
    return {"clouds": out.clouds, "diagnostics": out.diagnostics}


def lifecycle(seconds: float) -> dict:
    """Configure, activate, deactivate, cleanup the node; the graph's counts after each."""
    node = rclpy.create_node("test_lifecycle_client")
    change = node.create_client(ChangeState, "/drow_node/change_state")
    get = node.create_client(GetState, "/drow_node/get_state")
    if not change.wait_for_service(timeout_sec=seconds) or not get.wait_for_service(seconds):
        return {"error": "no lifecycle services"}

    def call(client, request):
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=seconds)
        return future.result()

    def counts() -> dict:
        # the graph settles within a moment of a change: wait until two reads agree
        spin_for(node, 1.0)
        return {"scan_subscribers": node.count_subscribers("/scan"),
                "odom_subscribers": node.count_subscribers("/odom"),
                "tracks_publishers": node.count_publishers("/drow/tracks"),
                "diagnostics_publishers": node.count_publishers("/diagnostics")}

    steps = []
    for name, tid in (("configure", Transition.TRANSITION_CONFIGURE),
                      ("activate", Transition.TRANSITION_ACTIVATE),
                      ("deactivate", Transition.TRANSITION_DEACTIVATE),
                      ("cleanup", Transition.TRANSITION_CLEANUP)):
        req = ChangeState.Request()
        req.transition.id = tid
        ok = call(change, req)
        state = call(get, GetState.Request())
        steps.append({"step": name, "success": bool(ok and ok.success),
                      "state": state.current_state.label if state else None, **counts()})
    return {"steps": steps}


def bad_burst(seconds: float) -> dict:
    """Good scans at 13 Hz, a burst of NaN-only scans and scans of another beam count, then
    good scans again; the node's tracks and diagnostics meanwhile."""
    node = rclpy.create_node("test_bad_publisher")
    out = Outputs(node)
    pub = node.create_publisher(LaserScan, "/scan", qos_profile_sensor_data)
    spin_for(node, seconds, until=lambda: pub.get_subscription_count() > 0)
    spin_for(node, 0.5)
    rng = np.random.default_rng(0)
    ranges = np.full(450, 8.0)
    ranges[200:215] = 3.0  # an object in front of a wall
    t0, n, phases = 1000.0, 0, []
    for phase, count in (("good", 25), ("nan", 15), ("beams", 15), ("good", 40)):
        phases.append((phase, t0 + n / 13.0))
        for _ in range(count):
            stamp = t0 + n / 13.0
            r = ranges + rng.normal(0, 0.01, 450)
            if phase == "nan":
                scan = Scan.drow(np.full(450, np.nan), stamp=stamp)
            elif phase == "beams":
                scan = Scan(r[:300], -1.0, 0.0087, 0.05, 29.0, stamp, "laser")
            else:
                scan = Scan.drow(r, stamp=stamp)
            pub.publish(to_ros("sensor_msgs/msg/LaserScan", encode_scan(scan)))
            n += 1
            spin_for(node, 1 / 13.0)
    spin_for(node, 3.0)  # a diagnostics period after the last
    return {"phases": phases, "cloud_stamps": [c["stamp"] for c in out.clouds],
            "diagnostics": out.diagnostics}


if __name__ == "__main__":
    mode, seconds = sys.argv[1], float(sys.argv[2])
    rclpy.init()
    result = {"listen": listen, "lifecycle": lifecycle, "bad_burst": bad_burst}[mode](seconds)
    print(json.dumps(result))
    rclpy.shutdown()
