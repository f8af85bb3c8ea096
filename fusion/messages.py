"""Tracks and detections as standard ROS 2 Jazzy messages (plain dicts for the MCAP writer).

Every encoder is a pure function returning the dict that
`drow_detect.data.mcap_io.McapLogWriter.write(topic, type_name, message, stamp)` (and an rclpy
message filled from it) takes; only types of the standard interface packages are used, so a
navigation stack, RViz or Foxglove read them without building anything. Encoders read any object
with the documented attributes (a `drow_track.types.Track`, a `drow_detect.detector.Detection`
or a look-alike), so this module needs neither torch nor a ROS install.

Tracks cloud (`sensor_msgs/PointCloud2`, one point per track, little-endian, height 1), the
fields in this order, offsets taken from a NumPy structured dtype with C alignment (so the
integer fields sit on 4-byte boundaries and `point_step` is a multiple of 4):

    x, y, z                  FLOAT32  position (m); z = 0 so viewers can draw the cloud
    vx, vy                   FLOAT32  velocity (m/s)
    cov_xx, cov_xy, cov_yy   FLOAT32  position covariance terms (m^2)
    cov_vxvx, cov_vxvy, cov_vyvy  FLOAT32  velocity covariance terms (m^2/s^2)
    p_<class>, ...           FLOAT32  class belief, one field per class, in the `classes` order
    confidence               FLOAT32  probability that the track is a real object now, [0, 1],
                                      where drow_track.config.ConfidenceConfig has a calibration
    time_since_seen          FLOAT32  stamp - last detection stamp (s); NaN where unknown
    size                     FLOAT32  footprint radius (m) of the most probable class
    id                       INT32    track id; INT32 because tentative tracks have negative ids
    status                   UINT8    0 tentative, 1 confirmed, 2 coasting, 3 deleted
    age                      UINT32   scans since the track started

"Most probable class" is the argmax of the belief over `classes` (ties: the first in `classes`
order), so the `size`, the marker colour and the label always agree with the `p_<class>` fields.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any, Protocol

import numpy as np

from drow_detect.data.ros_convert import CLASS_COLOURS, header, quaternion_from_yaw
from drow_detect.data.sources import PIPELINE_TOPIC_PREFIX
from drow_track.types import TrackStatus

TRACKS_TOPIC = PIPELINE_TOPIC_PREFIX + "tracks"  # "/drow/tracks"
TRACK_POSES_TOPIC = TRACKS_TOPIC + "/poses"
TRACK_MARKERS_TOPIC = TRACKS_TOPIC + "/markers"
DETECTIONS_PREFIX = PIPELINE_TOPIC_PREFIX + "detections"  # + "/" + the laser's topic: detections_topic
DIAGNOSTICS_TOPIC = "/diagnostics"


def detections_topic(laser_topic: str) -> str:
    """Where a laser's detections go: `DETECTIONS_PREFIX` + its topic, with one slash between
    (``/scan`` -> ``/drow/detections/scan``; a relative ``front/scan`` ->
    ``/drow/detections/front/scan``, not ``/drow/detectionsfront/scan``)."""
    return DETECTIONS_PREFIX + "/" + laser_topic.lstrip("/")

POINT_CLOUD2 = "sensor_msgs/msg/PointCloud2"
POSE_ARRAY = "geometry_msgs/msg/PoseArray"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"

# sensor_msgs/PointField datatypes
INT8, UINT8, INT16, UINT16, INT32, UINT32, FLOAT32, FLOAT64 = range(1, 9)
_NUMPY_OF_DATATYPE = {INT8: "i1", UINT8: "u1", INT16: "i2", UINT16: "u2", INT32: "i4",
                      UINT32: "u4", FLOAT32: "f4", FLOAT64: "f8"}
_DATATYPE_OF_NUMPY = {v: k for k, v in _NUMPY_OF_DATATYPE.items()}

STATUS_CODES: dict[TrackStatus, int] = {TrackStatus.TENTATIVE: 0, TrackStatus.CONFIRMED: 1,
                                        TrackStatus.COASTING: 2, TrackStatus.DELETED: 3}
"""`status` field codes; the tracker does not report deleted tracks, 3 only keeps this total."""
STATUS_OF_CODE: dict[int, TrackStatus] = {v: k for k, v in STATUS_CODES.items()}

MIN_SPEED = 0.05
"""Below this speed (m/s) a pose's orientation is the identity: the heading of noise is noise."""

# visualization_msgs/Marker types and actions
MARKER_ARROW, MARKER_CYLINDER, MARKER_TEXT = 0, 3, 9
MARKER_ADD, MARKER_DELETEALL = 0, 3
MARKER_NAMESPACES = ("tracks", "labels", "velocity")
"""Namespace of marker k of a track: 0 the cylinder, 1 the label, 2 the velocity arrow."""

DEFAULT_COLOURS: dict[str, tuple[float, float, float]] = dict(CLASS_COLOURS)
"""Class -> RGB in [0, 1]: wheelchair blue, walker orange, person green (the ground-truth
markers' palette, so a class has one colour in the viewer); other classes are UNKNOWN_COLOUR."""
UNKNOWN_COLOUR = (0.5, 0.5, 0.5)
HEIGHTS: dict[str, float] = {"person": 1.7}
"""Cylinder height (m) per class; DEFAULT_HEIGHT for the others (wheelchairs, walkers)."""
DEFAULT_HEIGHT = 1.2
MIN_ALPHA = 0.2
"""Marker alpha is the track confidence clamped to [MIN_ALPHA, 1], so weak tracks stay visible."""
LABEL_SIZE = 0.25    # text height (m)
ARROW_SHAFT = 0.05   # arrow shaft diameter (m)
ARROW_HEAD = 0.1     # arrow head diameter and length (m)

_INT32_MAX = 2**31 - 1


class TrackLike(Protocol):
    """What the track encoders read (a `drow_track.types.Track` has it); read-only, so frozen
    dataclasses match."""

    @property
    def id(self) -> int: ...
    @property
    def status(self) -> TrackStatus | str: ...
    @property
    def state(self) -> Any: ...          # [x, y, vx, vy]
    @property
    def covariance(self) -> Any: ...     # 4x4
    @property
    def class_probs(self) -> Mapping[str, float]: ...
    @property
    def confidence(self) -> float: ...
    @property
    def age(self) -> int: ...
    @property
    def last_seen(self) -> float: ...


class DetectionLike(Protocol):
    """What `detections_cloud` reads (a `drow_detect.detector.Detection` has it)."""

    @property
    def x(self) -> float: ...
    @property
    def y(self) -> float: ...
    @property
    def score(self) -> float: ...
    @property
    def cls(self) -> str | None: ...
    @property
    def probs(self) -> Mapping[str, float]: ...


# -- small helpers ---------------------------------------------------------------------------

def _check_classes(classes: Sequence[str]) -> list[str]:
    """The class list as given, refused when empty or with repeats (each names a field)."""
    names = [str(c) for c in classes]
    if not names:
        raise ValueError("classes must name at least one class")
    if len(set(names)) != len(names):
        raise ValueError(f"classes repeat a name: {names}")
    return names


def best_class(probs: Mapping[str, float], classes: Sequence[str]) -> str:
    """The most probable class of `classes` (ties and an empty belief: the first listed)."""
    return max(classes, key=lambda c: float(probs.get(c, 0.0)))


def _status_code(status: TrackStatus | str) -> int:
    """The UINT8 code of a status (a `TrackStatus` or its string value)."""
    try:
        return STATUS_CODES[TrackStatus(status)]
    except ValueError:
        raise ValueError(f"unknown track status {status!r}; expected one of "
                         f"{[s.value for s in TrackStatus]}") from None


def _track_arrays(track: TrackLike) -> tuple[np.ndarray, np.ndarray]:
    """(state (4,), covariance (4, 4)) as float64, refused when misshapen or not finite."""
    state = np.asarray(track.state, dtype=np.float64).reshape(-1)
    cov = np.asarray(track.covariance, dtype=np.float64)
    if state.shape != (4,) or cov.shape != (4, 4):
        raise ValueError(f"track {track.id}: state must be [x, y, vx, vy] and covariance 4x4, "
                         f"got shapes {state.shape} and {cov.shape}")
    if not np.all(np.isfinite(state)):
        raise ValueError(f"track {track.id}: state must be finite, got {state.tolist()}")
    return state, cov


def _cloud(stamp: float, frame_id: str, points: np.ndarray) -> dict:
    """A PointCloud2 dict (height 1, little-endian, dense) of a structured array's rows."""
    dtype = points.dtype
    fields = []
    for name in dtype.names:
        sub, offset = dtype.fields[name][:2]
        code = _DATATYPE_OF_NUMPY[sub.str.lstrip("<|=")]
        fields.append({"name": name, "offset": int(offset), "datatype": code, "count": 1})
    points = np.ascontiguousarray(points)
    return {"header": header(stamp, frame_id), "height": 1, "width": int(points.shape[0]),
            "fields": fields, "is_bigendian": False, "point_step": int(dtype.itemsize),
            "row_step": int(dtype.itemsize * points.shape[0]), "data": points.tobytes(),
            "is_dense": True}


def _get(obj: Any, name: str) -> Any:
    """A message field of a decoded message object or of a dict."""
    if isinstance(obj, Mapping):
        return obj[name]
    return getattr(obj, name)


# -- tracks cloud ----------------------------------------------------------------------------

_TRACK_FLOATS = ("x", "y", "z", "vx", "vy", "cov_xx", "cov_xy", "cov_yy",
                 "cov_vxvx", "cov_vxvy", "cov_vyvy")
_TRACK_TAIL = (("confidence", "f4"), ("time_since_seen", "f4"), ("size", "f4"),
               ("id", "i4"), ("status", "u1"), ("age", "u4"))
_COV_INDEX = {"cov_xx": (0, 0), "cov_xy": (0, 1), "cov_yy": (1, 1),
              "cov_vxvx": (2, 2), "cov_vxvy": (2, 3), "cov_vyvy": (3, 3)}


def tracks_dtype(classes: Sequence[str]) -> np.dtype:
    """The little-endian, C-aligned point layout of the tracks cloud (module docstring)."""
    names = _check_classes(classes)
    spec = ([(n, "<f4") for n in _TRACK_FLOATS] + [(f"p_{c}", "<f4") for c in names]
            + [(n, "<" + t if t != "u1" else t) for n, t in _TRACK_TAIL])
    return np.dtype(spec, align=True)


def tracks_cloud(stamp: float, frame_id: str, tracks: Sequence[TrackLike],
                 classes: Sequence[str], sizes: Mapping[str, float]) -> dict:
    """Tracks as a `sensor_msgs/PointCloud2` dict, one point per track (layout: module doc).

    The cloud is what costmap layers and planners read directly: every number a planner needs
    (position, velocity, their covariances, class belief, size) is a named field. `sizes` maps
    each class to its footprint radius (m); a track whose most probable class has no size is
    refused, since a planner would read 0 as "no obstacle".
    """
    names = _check_classes(classes)
    points = np.zeros(len(tracks), dtype=tracks_dtype(names))
    for i, t in enumerate(tracks):
        state, cov = _track_arrays(t)
        cls = best_class(t.class_probs, names)
        if cls not in sizes:
            raise ValueError(f"track {t.id}: no size for class '{cls}' in sizes {dict(sizes)}")
        if not -_INT32_MAX - 1 <= int(t.id) <= _INT32_MAX:
            raise ValueError(f"track id {t.id} does not fit the INT32 id field")
        row = points[i]
        row["x"], row["y"], row["vx"], row["vy"] = state
        for field, (a, b) in _COV_INDEX.items():
            row[field] = cov[a, b]
        for c in names:
            row[f"p_{c}"] = float(t.class_probs.get(c, 0.0))
        row["confidence"] = float(t.confidence)
        row["time_since_seen"] = float(stamp) - float(t.last_seen)
        row["size"] = float(sizes[cls])
        row["id"] = int(t.id)
        row["status"] = _status_code(t.status)
        row["age"] = int(t.age)
    return _cloud(stamp, frame_id, points)


def _cloud_points(msg: Any, required: Mapping[str, int]) -> np.ndarray:
    """The points of a PointCloud2 (object or dict) as a structured array of every field,
    after checking that each `required` field is there with its datatype and count 1."""
    fields = {str(_get(f, "name")): f for f in _get(msg, "fields")}
    for name, code in required.items():
        if name not in fields:
            raise ValueError(f"PointCloud2 lacks the field '{name}' (has {sorted(fields)})")
        got = int(_get(fields[name], "datatype"))
        if got != code:
            raise ValueError(f"PointCloud2 field '{name}' has datatype {got}, expected {code}")
        if int(_get(fields[name], "count")) != 1:
            raise ValueError(f"PointCloud2 field '{name}' has count "
                             f"{_get(fields[name], 'count')}, expected 1")
    order = ">" if bool(_get(msg, "is_bigendian")) else "<"
    formats = []
    for name, f in fields.items():
        code = int(_get(f, "datatype"))
        if code not in _NUMPY_OF_DATATYPE:
            raise ValueError(f"PointCloud2 field '{name}' has unknown datatype {code}")
        formats.append(order + _NUMPY_OF_DATATYPE[code])
    point_step, row_step = int(_get(msg, "point_step")), int(_get(msg, "row_step"))
    width, height = int(_get(msg, "width")), int(_get(msg, "height"))
    dtype = np.dtype({"names": list(fields), "formats": formats, "itemsize": point_step,
                      "offsets": [int(_get(f, "offset")) for f in fields.values()]})
    data = bytes(_get(msg, "data"))
    if len(data) < row_step * height or row_step < point_step * width:
        raise ValueError(f"PointCloud2 data holds {len(data)} bytes, fewer than its {height} "
                         f"rows of {width} points of {point_step} bytes (row_step {row_step})")
    rows = [np.frombuffer(data, dtype=dtype, count=width, offset=r * row_step)
            for r in range(height)]
    return np.concatenate(rows) if rows else np.zeros(0, dtype=dtype)


def tracks_from_cloud(msg: Any) -> list[dict]:
    """Decode a tracks cloud (decoded message object or dict) by its field names and offsets.

    One dict per point: the scalar fields by name (floats, `id`/`age` ints), `status` as a
    `TrackStatus`, and `class_probs` {class: belief} from the `p_<class>` fields. A cloud that
    lacks a required field or has it with another datatype is refused with a ValueError naming
    the field, so a subscriber never reads a foreign cloud as tracks.
    """
    required = {n: FLOAT32 for n in _TRACK_FLOATS}
    required.update({n: _DATATYPE_OF_NUMPY[t] for n, t in _TRACK_TAIL})
    points = _cloud_points(msg, required)
    beliefs = [n for n in points.dtype.names if n.startswith("p_")]
    for n in beliefs:
        if points.dtype.fields[n][0].kind != "f":
            raise ValueError(f"PointCloud2 field '{n}' (a class belief) must be floating point")
    out = []
    for row in points:
        d: dict[str, Any] = {n: float(row[n]) for n in _TRACK_FLOATS + ("confidence",
                                                                        "time_since_seen",
                                                                        "size")}
        d["id"], d["age"] = int(row["id"]), int(row["age"])
        code = int(row["status"])
        if code not in STATUS_OF_CODE:
            raise ValueError(f"PointCloud2 field 'status' holds unknown code {code}")
        d["status"] = STATUS_OF_CODE[code]
        d["class_probs"] = {n[2:]: float(row[n]) for n in beliefs}
        out.append(d)
    return out


# -- pose array ------------------------------------------------------------------------------

def heading_quaternion(vx: float, vy: float) -> dict:
    """Orientation along the velocity (yaw = atan2(vy, vx)); identity below MIN_SPEED."""
    if math.hypot(vx, vy) < MIN_SPEED:
        return quaternion_from_yaw(0.0)
    return quaternion_from_yaw(math.atan2(vy, vx))


def tracks_pose_array(stamp: float, frame_id: str, tracks: Sequence[TrackLike]) -> dict:
    """Tracks as a `geometry_msgs/PoseArray` dict: one pose per track, in the given order,
    oriented along its velocity, for consumers that want positions and headings only."""
    poses = []
    for t in tracks:
        x, y, vx, vy = _track_arrays(t)[0]
        poses.append({"position": {"x": float(x), "y": float(y), "z": 0.0},
                      "orientation": heading_quaternion(float(vx), float(vy))})
    return {"header": header(stamp, frame_id), "poses": poses}


# -- markers ---------------------------------------------------------------------------------

def marker_id(track_id: int, k: int) -> int:
    """Marker id of marker k (0 cylinder, 1 label, 2 arrow) of a track: stable per track id,
    unique in the array. Track ids are folded onto 1, 2, ... (0, -1, 1, -2, ... -> 1, 2, 3, 4,
    ...) so negative tentative ids get ids of their own; 0 is the DELETEALL marker's."""
    if k not in (0, 1, 2):
        raise ValueError(f"marker index must be 0, 1 or 2, got {k}")
    n = 2 * track_id if track_id >= 0 else -2 * track_id - 1
    mid = 3 * (n + 1) + k
    if mid > _INT32_MAX:
        raise ValueError(f"track id {track_id} is too large for an INT32 marker id")
    return mid


def _colour(rgb: Sequence[float], alpha: float) -> dict:
    r, g, b = (float(v) for v in rgb)
    return {"r": r, "g": g, "b": b, "a": float(alpha)}


def _point(x: float, y: float, z: float) -> dict:
    return {"x": float(x), "y": float(y), "z": float(z)}


def _track_markers(hdr: dict, t: TrackLike, names: list[str], sizes: Mapping[str, float],
                   palette: Mapping[str, Sequence[float]]) -> list[dict]:
    """The cylinder, label and velocity arrow of one track."""
    x, y, vx, vy = _track_arrays(t)[0]
    cls = best_class(t.class_probs, names)
    if cls not in sizes:
        raise ValueError(f"track {t.id}: no size for class '{cls}' in sizes {dict(sizes)}")
    radius, height = float(sizes[cls]), HEIGHTS.get(cls, DEFAULT_HEIGHT)
    rgb = palette.get(cls, UNKNOWN_COLOUR)
    alpha = min(1.0, max(MIN_ALPHA, float(t.confidence)))
    identity = quaternion_from_yaw(0.0)
    common = {"header": hdr, "action": MARKER_ADD, "lifetime": {"sec": 0, "nanosec": 0},
              "frame_locked": False}
    cylinder = {**common, "ns": MARKER_NAMESPACES[0], "id": marker_id(int(t.id), 0),
                "type": MARKER_CYLINDER,
                "pose": {"position": _point(x, y, height / 2.0), "orientation": identity},
                "scale": _point(2.0 * radius, 2.0 * radius, height),
                "color": _colour(rgb, alpha)}
    label = {**common, "ns": MARKER_NAMESPACES[1], "id": marker_id(int(t.id), 1),
             "type": MARKER_TEXT,
             "pose": {"position": _point(x, y, height + LABEL_SIZE), "orientation": identity},
             "scale": _point(0.0, 0.0, LABEL_SIZE), "color": _colour(rgb, 1.0),
             "text": f"{t.id} {cls} {float(t.class_probs.get(cls, 0.0)):.2f}"}
    arrow = {**common, "ns": MARKER_NAMESPACES[2], "id": marker_id(int(t.id), 2),
             "type": MARKER_ARROW,
             "pose": {"position": _point(0.0, 0.0, 0.0), "orientation": identity},
             "scale": _point(ARROW_SHAFT, ARROW_HEAD, ARROW_HEAD), "color": _colour(rgb, alpha),
             "points": [_point(x, y, height), _point(x + vx, y + vy, height)]}
    return [cylinder, label, arrow]


def tracks_markers(stamp: float, frame_id: str, tracks: Sequence[TrackLike],
                   classes: Sequence[str], sizes: Mapping[str, float],
                   colours: Mapping[str, Sequence[float]] | None = None) -> dict:
    """Tracks as a `visualization_msgs/MarkerArray` dict for RViz/Foxglove.

    First a DELETEALL marker (id 0) clearing the previous frame's markers, then per track, in
    namespaces "tracks", "labels", "velocity": a CYLINDER of the class's radius and height
    (HEIGHTS, DEFAULT_HEIGHT) coloured by the most probable class, alpha by confidence; a
    TEXT_VIEW_FACING label "id class p" above it; an ARROW from the top of the cylinder to one
    second of motion ahead (points (x, y, h) -> (x + vx, y + vy, h)). Lifetimes are 0: each
    array is replaced by the next one's DELETEALL. `colours` overrides DEFAULT_COLOURS per class.
    """
    names = _check_classes(classes)
    palette = {**DEFAULT_COLOURS, **(colours or {})}
    hdr = header(stamp, frame_id)
    markers = [{"header": hdr, "ns": "", "id": 0, "action": MARKER_DELETEALL}]
    for t in tracks:
        markers.extend(_track_markers(hdr, t, names, sizes, palette))
    return {"markers": markers}


# -- detections cloud ------------------------------------------------------------------------

def detections_dtype(classes: Sequence[str]) -> np.dtype:
    """Point layout of the detections cloud: x, y, z, score, p_<class>... FLOAT32, class UINT8
    (index into `classes`), C-aligned and little-endian."""
    names = _check_classes(classes)
    spec = ([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("score", "<f4")]
            + [(f"p_{c}", "<f4") for c in names] + [("class", "u1")])
    return np.dtype(spec, align=True)


def detections_cloud(stamp: float, frame_id: str, detections: Sequence[DetectionLike],
                     classes: Sequence[str]) -> dict:
    """One laser's single-scan detections as a `sensor_msgs/PointCloud2` dict in its frame.

    `class` is the index of the detection's `cls` in `classes`; a detection without a class
    (`cls` None) takes its most probable one. A class not in `classes` is refused.
    """
    names = _check_classes(classes)
    if len(names) > 256:
        raise ValueError(f"{len(names)} classes do not fit the UINT8 class field")
    points = np.zeros(len(detections), dtype=detections_dtype(names))
    for i, d in enumerate(detections):
        if not (math.isfinite(d.x) and math.isfinite(d.y)):
            raise ValueError(f"detection {i}: position must be finite, got ({d.x}, {d.y})")
        probs = getattr(d, "probs", None) or {}
        cls = d.cls if d.cls is not None else best_class(probs, names)
        if cls not in names:
            raise ValueError(f"detection {i}: class '{cls}' is not one of {names}")
        row = points[i]
        row["x"], row["y"], row["score"] = float(d.x), float(d.y), float(d.score)
        for c in names:
            row[f"p_{c}"] = float(probs.get(c, 0.0))
        row["class"] = names.index(cls)
    return _cloud(stamp, frame_id, points)


# -- diagnostics -----------------------------------------------------------------------------

def format_value(value: float | int | str) -> str:
    """A diagnostic value as text: str as is, bool "true"/"false", int in decimal, any other
    real number by `repr(float(v))` (the shortest text that reads back to the same float:
    "0.1", "nan", "inf")."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    raise TypeError(f"diagnostic value {value!r} must be a str, int or float")


def diagnostics(stamp: float, name: str, hardware_id: str,
                values: Mapping[str, float | int | str], level: int = 0,
                message: str = "") -> dict:
    """A `diagnostic_msgs/DiagnosticArray` dict with one status (rates, dropped scans, resets):
    `level` 0 OK, 1 WARN, 2 ERROR, 3 STALE; `values` become KeyValues in their order, as text
    (`format_value`)."""
    if int(level) not in (0, 1, 2, 3):
        raise ValueError(f"diagnostic level must be 0 (OK), 1 (WARN), 2 (ERROR) or 3 (STALE), "
                         f"got {level}")
    status = {"level": int(level), "name": str(name), "message": str(message),
              "hardware_id": str(hardware_id),
              "values": [{"key": str(k), "value": format_value(v)} for k, v in values.items()]}
    return {"header": header(stamp, ""), "status": [status]}


__all__ = ["DIAGNOSTIC_ARRAY", "MARKER_ARRAY", "POINT_CLOUD2", "POSE_ARRAY", "STATUS_CODES",
           "best_class", "detections_cloud", "detections_dtype", "diagnostics", "format_value",
           "heading_quaternion", "marker_id", "tracks_cloud", "tracks_dtype",
           "tracks_from_cloud", "tracks_markers", "tracks_pose_array"]
