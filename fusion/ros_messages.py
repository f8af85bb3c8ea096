"""rclpy message objects from the plain dicts of `fusion.messages` (and decoded MCAP messages).

One generic converter, so the field logic lives once, in `fusion.messages` (and
`drow_detect.data.ros_convert`): `to_ros(type_name, fields)` builds the rclpy class of a ROS 2
type name ("sensor_msgs/msg/PointCloud2") and fills it from a dict, descending into nested
messages and sequences by the class's own `SLOT_TYPES`. A key the message lacks, or a value of
the wrong kind, is refused with a ValueError naming the field's path ("markers[3].pose.x").
Needs the ROS 2 Python packages (the `ros-jazzy-*` wheels); imported only by the ROS tools.
"""

from __future__ import annotations

import array
import importlib
from collections.abc import Mapping
from functools import lru_cache
from typing import Any

from rosidl_parser.definition import AbstractSequence, Array, NamespacedType

_ARRAY_CODES = {"float": "f", "double": "d", "int8": "b", "uint8": "B", "int16": "h",
                "uint16": "H", "int32": "i", "uint32": "I", "int64": "q", "uint64": "Q"}
"""Basic element type -> `array.array` typecode, as rclpy stores numeric sequences."""


@lru_cache(maxsize=None)
def message_class(type_name: str) -> type:
    """The rclpy class of a ROS 2 type name ("pkg/msg/Name" or "pkg/Name"); ImportError
    names the package when it has no Python module installed (e.g. tf2_msgs)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"'{type_name}' is not a ROS 2 message type name (pkg/msg/Name)")
    pkg, kind, name = parts
    try:
        module = importlib.import_module(f"{pkg}.{kind}")
    except ImportError as exc:
        raise ImportError(f"message type '{type_name}': no Python package '{pkg}' "
                          f"({exc})") from None
    try:
        return getattr(module, name)
    except AttributeError:
        raise ImportError(f"message type '{type_name}': '{pkg}.{kind}' has no '{name}'") from None


def _class_of(t: NamespacedType) -> type:
    return message_class("/".join([*t.namespaces, t.name]))


def _value(slot: Any, value: Any, path: str) -> Any:
    """`value` as the rclpy field of rosidl type `slot` wants it."""
    if isinstance(slot, NamespacedType):
        if isinstance(value, Mapping):
            return fill(_class_of(slot)(), value, path)
        if type(value).__name__ == slot.name and not isinstance(value, Mapping):
            return value  # already a message object of that type
        raise ValueError(f"field '{path}' must be a {'/'.join(slot.namespaces)}/{slot.name} "
                         f"(a dict), got {type(value).__name__}")
    if isinstance(slot, (AbstractSequence, Array)):
        if isinstance(value, (str, Mapping)) or not hasattr(value, "__iter__"):
            raise ValueError(f"field '{path}' must be a sequence, got {type(value).__name__}")
        inner = slot.value_type
        if isinstance(inner, NamespacedType):
            return [_value(inner, v, f"{path}[{i}]") for i, v in enumerate(value)]
        code = _ARRAY_CODES.get(getattr(inner, "typename", ""))
        if code is not None and not isinstance(slot, Array):
            return array.array(code, value)  # bytes: their bytes; else the numbers
        return [_value(inner, v, f"{path}[{i}]") for i, v in enumerate(value)]
    if getattr(slot, "typename", None) == "octet" and isinstance(value, int):
        return bytes([value])  # a `byte` field (DiagnosticStatus.level) takes one byte
    return value


def fill(msg: Any, fields: Mapping[str, Any], path: str = "") -> Any:
    """Set `msg`'s fields from `fields` (nested dicts and lists), in place; returns `msg`."""
    slots = dict(zip(msg.__slots__, msg.SLOT_TYPES))
    for key, value in fields.items():
        where = f"{path}.{key}" if path else key
        slot = slots.get(f"_{key}")
        if slot is None:
            raise ValueError(f"field '{where}': {type(msg).__name__} has no such field "
                             f"(has {sorted(s[1:] for s in slots)})")
        try:
            setattr(msg, key, _value(slot, value, where))
        except (AssertionError, TypeError, OverflowError) as exc:
            raise ValueError(f"field '{where}' of {type(msg).__name__}: value {value!r:.60} "
                             f"refused ({exc or 'wrong type or range'})") from None
    return msg


def to_ros(type_name: str, fields: Mapping[str, Any]) -> Any:
    """A new rclpy message of `type_name` filled from the dict `fields`."""
    return fill(message_class(type_name)(), fields)


__all__ = ["fill", "message_class", "to_ros"]
