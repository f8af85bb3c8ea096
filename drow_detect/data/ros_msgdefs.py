"""ROS 2 message definitions for MCAP schemas, read from the installed interface packages.

An MCAP ``ros2msg`` schema is the type's ``.msg`` text followed by every type it depends on,
each after a ``MSG: pkg/Type`` separator (what rosbag2 writes). The ``.msg`` files come from the
installed ``ros-jazzy-*`` interface packages (``<prefix>/share/<pkg>/msg``) or any prefix on
``AMENT_PREFIX_PATH``, so the schemas are exactly Jazzy's. ``tf2_msgs`` has no pip package; its
one-line ``TFMessage`` is given here.
"""

from __future__ import annotations

import functools
import os
import re
import sys
from pathlib import Path

SEPARATOR = "=" * 80
_BUILTIN = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
            "int32", "uint32", "int64", "uint64", "string", "wstring"}
_EXTRA = {"tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms\n"}


def _prefixes() -> list[Path]:
    paths = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return paths + [Path(sys.prefix)]


def _normalise(type_name: str, package: str | None = None) -> str:
    """`pkg/Type`, `pkg/msg/Type` or a package-relative `Type` -> `pkg/msg/Type`."""
    parts = type_name.split("/")
    if len(parts) == 1:
        if package is None:
            raise ValueError(f"message type '{type_name}' needs a package")
        return f"{package}/msg/{parts[0]}"
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return type_name


@functools.lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """The `.msg` text of one type (comments and blank lines removed)."""
    full = _normalise(type_name)
    if full in _EXTRA:
        return _EXTRA[full]
    package, _, name = full.split("/")
    for prefix in _prefixes():
        path = prefix / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            lines = [line.split("#", 1)[0].rstrip() for line in path.read_text().splitlines()]
            return "\n".join(line for line in lines if line.strip()) + "\n"
    raise FileNotFoundError(
        f"message definition {full} not found under {', '.join(map(str, _prefixes()))}; "
        f"install the ros-jazzy-{package.replace('_', '-')} package")


def _dependencies(full: str) -> list[str]:
    package = full.split("/")[0]
    deps = []
    for line in msg_text(full).splitlines():
        base = re.sub(r"\[.*\]$", "", line.split()[0])  # drop array suffixes
        base = re.sub(r"<=\d+$", "", base)              # drop bounded-string suffixes
        if base in _BUILTIN:  # constants are always of builtin types
            continue
        deps.append(_normalise(base, package))
    return deps


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """Full MCAP `ros2msg` schema text for `type_name` (e.g. 'sensor_msgs/msg/LaserScan')."""
    root = _normalise(type_name)
    order: list[str] = []
    stack = list(reversed(_dependencies(root)))
    while stack:
        dep = stack.pop()
        if dep in order or dep == root:
            continue
        order.append(dep)
        stack.extend(reversed(_dependencies(dep)))
    parts = [msg_text(root).rstrip("\n")]
    for dep in order:
        pkg, _, name = dep.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{msg_text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"
