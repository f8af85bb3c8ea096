"""Conversions between this project's values and ROS 2 message fields (stamps, yaw, ground truth).

Encoders build plain dicts (what the MCAP ROS 2 writer serialises); decoders read any object with
the message's attributes (a decoded MCAP message or an rclpy message alike).

Ground-truth layout on MCAP topics (documented in the README):
- ``/ground_truth/objects``: ``visualization_msgs/MarkerArray`` on every scan. Marker 0 is a
  DELETEALL marker whose header carries the scan's stamp and laser frame and whose ``id`` is the
  scan's seq; then one ARROW marker per object: ``ns`` = class name, ``id`` = object id,
  ``pose.position`` = (x, y, 0) in the laser frame, ``points`` = [(0, 0, 0), (vx, vy, 0)], i.e.
  the arrow is one second of motion; ``text`` = ``"returns N"`` where the source knows the beams
  that returned from the object (the simulator), else empty. Objects that exist in view but are
  not labelled (too few returns: "don't care") follow as the same markers with ``text`` =
  ``"unlabelled"`` or ``"unlabelled returns N"``, drawn faint.
- ``/ground_truth/annotations/<class>``: ``geometry_msgs/PoseArray`` on annotated scans only, one
  per class; header = scan stamp and laser frame; one pose per annotated centre (x, y, 0).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from drow_detect.data.ground_truth import Annotations, GtFrame, GtObject

GT_OBJECTS_TOPIC = "/ground_truth/objects"
ANNOTATION_TOPIC_PREFIX = "/ground_truth/annotations/"
MARKER_ARROW, MARKER_DELETEALL = 0, 3
UNLABELLED = "unlabelled"
"""First word of a ground-truth marker's text for an object in view that is not labelled."""
CLASS_COLOURS = {"wheelchair": (0.12, 0.47, 0.71), "walker": (1.0, 0.5, 0.05),
                 "person": (0.17, 0.63, 0.17)}


def stamp_to_ros(stamp: float) -> dict:
    """Float seconds -> builtin_interfaces/Time fields (nanoseconds rounded, carry handled)."""
    ns = int(round(stamp * 1e9)) if abs(stamp) < 9e9 else int(stamp) * 10**9
    sec, nanosec = divmod(ns, 10**9)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def stamp_from_ros(t: Any) -> float:
    return float(t.sec) + 1e-9 * float(t.nanosec)


def stamp_to_ns(stamp: float) -> int:
    t = stamp_to_ros(stamp)
    return t["sec"] * 10**9 + t["nanosec"]


def quaternion_from_yaw(phi: float) -> dict:
    return {"x": 0.0, "y": 0.0, "z": math.sin(phi / 2.0), "w": math.cos(phi / 2.0)}


def yaw_from_quaternion(q: Any) -> float:
    """Yaw (rotation about z) of a quaternion, in (-pi, pi]."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def header(stamp: float, frame_id: str) -> dict:
    return {"stamp": stamp_to_ros(stamp), "frame_id": frame_id}


def encode_ground_truth(stamp: float, frame_id: str, frame: GtFrame) -> dict:
    """A GtFrame as a MarkerArray dict (layout in the module docstring)."""
    hdr = header(stamp, frame_id)
    markers = [{"header": hdr, "ns": "", "id": int(frame.seq), "action": MARKER_DELETEALL}]
    for unlabelled, objects in ((False, frame.objects), (True, frame.unlabelled)):
        for o in objects:
            r, g, b = CLASS_COLOURS.get(o.cls, (0.5, 0.5, 0.5))
            text = " ".join(([UNLABELLED] if unlabelled else [])
                            + ([] if o.returns is None else [f"returns {int(o.returns)}"]))
            markers.append({
                "header": hdr, "ns": o.cls, "id": int(o.id), "type": MARKER_ARROW, "action": 0,
                "pose": {"position": {"x": o.x, "y": o.y, "z": 0.0},
                         "orientation": quaternion_from_yaw(0.0)},
                "scale": {"x": 0.05, "y": 0.1, "z": 0.1},
                "color": {"r": r, "g": g, "b": b, "a": 0.3 if unlabelled else 1.0},
                "points": [{"x": 0.0, "y": 0.0, "z": 0.0}, {"x": o.vx, "y": o.vy, "z": 0.0}],
                "text": text,
            })
    return {"markers": markers}


def decode_ground_truth(msg: Any) -> tuple[float, str, GtFrame]:
    """MarkerArray -> (stamp, frame_id, GtFrame); inverse of `encode_ground_truth`."""
    markers = list(msg.markers)
    if not markers or markers[0].action != MARKER_DELETEALL:
        raise ValueError("ground-truth MarkerArray must start with a DELETEALL marker "
                         "carrying the stamp and seq")
    head = markers[0]
    objects: list[GtObject] = []
    unlabelled: list[GtObject] = []
    for m in markers[1:]:
        if len(m.points) != 2:
            raise ValueError(f"ground-truth marker {m.ns}/{m.id}: expected 2 points, "
                             f"got {len(m.points)}")
        words = str(getattr(m, "text", "") or "").split()
        dont_care = bool(words) and words[0] == UNLABELLED
        words = words[1:] if dont_care else words
        returns = None
        if words:
            if len(words) != 2 or words[0] != "returns" or not words[1].isdigit():
                raise ValueError(f"ground-truth marker {m.ns}/{m.id}: text {m.text!r} is not "
                                 f"'[unlabelled] [returns N]'")
            returns = int(words[1])
        (unlabelled if dont_care else objects).append(GtObject(
            int(m.id), str(m.ns), float(m.pose.position.x), float(m.pose.position.y),
            float(m.points[1].x - m.points[0].x), float(m.points[1].y - m.points[0].y), returns))
    stamp = stamp_from_ros(head.header.stamp)
    return stamp, str(head.header.frame_id), GtFrame(int(head.id), stamp, tuple(objects),
                                                     tuple(unlabelled))


def encode_annotations(stamp: float, frame_id: str, annotations: Annotations) -> dict[str, dict]:
    """Annotations -> {topic: PoseArray dict}, one topic per annotated class."""
    out = {}
    for cls in annotations.centres:
        xy = annotations.xy(cls)
        out[ANNOTATION_TOPIC_PREFIX + cls] = {
            "header": header(stamp, frame_id),
            "poses": [{"position": {"x": float(x), "y": float(y), "z": 0.0},
                       "orientation": quaternion_from_yaw(0.0)} for x, y in xy]}
    return out


def decode_pose_array_xy(msg: Any) -> np.ndarray:
    """PoseArray -> (k, 2) positions."""
    return np.array([[p.position.x, p.position.y] for p in msg.poses],
                    dtype=np.float64).reshape(-1, 2)


def polar_from_xy(xy: np.ndarray) -> np.ndarray:
    """(k, 2) Cartesian -> (k, 2) (r, phi), the DROW annotation convention."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    return np.stack([np.hypot(xy[:, 0], xy[:, 1]), np.arctan2(xy[:, 1], xy[:, 0])], axis=1)


def encode_scan(scan: Any) -> dict:
    """A `Scan` as a sensor_msgs/LaserScan dict (ranges as given: no-return stays NaN/inf/0)."""
    return {"header": header(scan.stamp, scan.frame_id),
            "angle_min": scan.angle_min, "angle_max": scan.angle_max,
            "angle_increment": scan.angle_increment, "time_increment": scan.time_increment,
            "scan_time": 0.0,
            "range_min": scan.range_min,
            "range_max": scan.range_max,
            "ranges": [float(r) for r in scan.ranges], "intensities": []}


def message_dict(msg: Any) -> Any:
    """A decoded ROS message (mcap_ros2's slotted objects) as the plain dicts and lists the
    writer encodes: copying a message keeps every field."""
    slots = getattr(type(msg), "__slots__", None)
    if slots is not None and not isinstance(msg, (str, bytes)):
        return {name: message_dict(getattr(msg, name)) for name in slots}
    if isinstance(msg, (list, tuple)):
        return [message_dict(v) for v in msg]
    return msg
