"""tf2_msgs/msg/TFMessage (no wheel exists; tools/build_tf2_msgs.py builds it into the venv) goes
through a real publisher and subscription: each side in its own process on a private ROS domain
(the `ros` fixture of conftest), the sides being this module run as
`python -m tests.ros.test_tf2_msgs talk|listen SECONDS`."""

from __future__ import annotations

import json
import sys
import time

import pytest

try:
    from tf2_msgs.msg import TFMessage
except ImportError as exc:
    pytest.skip(f"tf2_msgs is not importable ({exc}); it has no wheel: "
                "python tools/build_tf2_msgs.py builds it into the venv", allow_module_level=True)

from geometry_msgs.msg import TransformStamped  # noqa: E402

TOPIC = "/tf2_msgs_test"


def sample() -> TFMessage:
    """Two transforms whose every field differs from its default."""
    transforms = []
    for i, (parent, child) in enumerate([("odom", "base_link"), ("base_link", "laser")]):
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = parent, child
        t.header.stamp.sec, t.header.stamp.nanosec = 100 + i, 250_000_000 * (i + 1)
        tr = t.transform.translation
        tr.x, tr.y, tr.z = 1.5 + i, -2.25 * (i + 1), 0.125 + i
        rot = t.transform.rotation
        rot.x, rot.y, rot.z, rot.w = 0.0, 0.0, 0.6 if i else -0.28, 0.8 if i else 0.96
        transforms.append(t)
    return TFMessage(transforms=transforms)


def as_dicts(message: TFMessage) -> list[dict]:
    return [{"frame": t.header.frame_id, "child": t.child_frame_id,
             "stamp": [t.header.stamp.sec, t.header.stamp.nanosec],
             "translation": [t.transform.translation.x, t.transform.translation.y,
                             t.transform.translation.z],
             "rotation": [t.transform.rotation.x, t.transform.rotation.y,
                          t.transform.rotation.z, t.transform.rotation.w]}
            for t in message.transforms]


def test_tf_message_round_trip(ros) -> None:
    listener = ros.start(sys.executable, "-m", "tests.ros.test_tf2_msgs", "listen", "20")
    talker = ros.start(sys.executable, "-m", "tests.ros.test_tf2_msgs", "talk", "25")
    seen = ros.result(listener, timeout=40)
    _, talker_err = ros.stop(talker)
    assert seen["transforms"] is not None, f"no TFMessage arrived; talker log:\n{talker_err}"
    assert seen["transforms"] == as_dicts(sample())


def side(mode: str, seconds: float) -> dict:
    """`talk`: publish sample() every 0.1 s; `listen`: the first TFMessage received."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node(f"tf2_msgs_test_{mode}")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    got: list[TFMessage] = []
    pub = None
    if mode == "talk":
        pub = node.create_publisher(TFMessage, TOPIC, qos)
    else:
        node.create_subscription(TFMessage, TOPIC, got.append, qos)
    end = time.monotonic() + seconds
    try:
        while time.monotonic() < end and not got:
            if pub is not None:
                pub.publish(sample())
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # the talker is stopped with SIGINT
    node.destroy_node()
    rclpy.try_shutdown()
    return {"transforms": as_dicts(got[0]) if got else None}


if __name__ == "__main__":
    print(json.dumps(side(sys.argv[1], float(sys.argv[2]))))
