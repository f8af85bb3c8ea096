"""Detections as JSON Lines: the one schema, with its one reader and writer (no torch needed).

One line per scan, classes by name::

    {"seq": 17, "stamp": 1.31, "frame_id": "laser", "detections": [{"x": 2.1, "y": -0.4,
     "score": 0.93, "class": "walker", "probs": {"wheelchair": 0.02, "walker": 0.88, ...}}],
     "pose": [x, y, phi]}

`seq` is an integer or null (MCAP scans have none); `stamp` a finite number of seconds;
`frame_id` the frame of the positions (absent: `FIXED_FRAME`, odom); `detections` a list of
`Detection.from_json` entries (`drow_detect.detection`: finite numbers, score and beliefs in
[0, 1], a class of the configured set, `probs` optional); `pose`, optional, the pose of
`frame_id` in the fixed frame at the scan's stamp, for readers that move the detections there
(`fusion.track_cli`; `drow-detect` writes laser-frame lines without it).

Every reader goes through `iter_lines`: blank lines are skipped, every good line is delivered
before a bad one raises `DetectionsFormatError` naming ``file:line`` (also for text that is not
UTF-8, a value beyond the float range and JSON nested too deeply). A detection of a class outside
the configured set is an error, or with ``drop_unknown`` left out of its line.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from drow_detect.data.ground_truth import CLASSES
from drow_detect.data.text_lines import text_lines
from drow_detect.detection import Detection, UnknownClassError, json_number
from drow_detect.poses import Pose

FIXED_FRAME = "odom"
"""The frame of a line without `frame_id`: the fixed (odometry) frame tracking happens in."""

WHAT = "bad detections line: "
"""What an error message says after ``file:line:`` (`iter_lines` takes another)."""


class DetectionsFormatError(ValueError):
    """A bad detections line; the message starts with ``file:line:``."""


@dataclass(frozen=True)
class ScanDetections:
    """The detections of one scan with the scan's identity (seq may be None) and, if the line
    gives it, the pose of `frame_id` in the fixed frame."""

    seq: int | None
    stamp: float
    frame_id: str
    detections: tuple[Detection, ...]
    pose: Pose | None = None

    def to_json(self) -> dict:
        out: dict[str, Any] = {"seq": self.seq, "stamp": self.stamp, "frame_id": self.frame_id,
                               "detections": [d.to_json() for d in self.detections]}
        if self.pose is not None:
            out["pose"] = [float(v) for v in self.pose]
        return out

    @classmethod
    def from_json(cls, obj: Any, classes: Sequence[str] = CLASSES,
                  drop_unknown: bool = False) -> "ScanDetections":
        """From a decoded line, checked (see the module doc); ValueError says what is wrong."""
        if not isinstance(obj, dict):
            raise ValueError("line must be a JSON object")
        for key in ("seq", "stamp", "detections"):
            if key not in obj:
                raise ValueError(f"missing key '{key}'")
        seq = obj["seq"]
        if seq is not None and (isinstance(seq, bool) or not isinstance(seq, int)):
            raise ValueError(f"seq must be an integer or null, got {seq!r}")
        stamp = json_number(obj["stamp"], "stamp")
        frame_id = obj.get("frame_id", FIXED_FRAME)
        if not isinstance(frame_id, str):
            raise ValueError(f"frame_id must be a string, got {frame_id!r}")
        if not isinstance(obj["detections"], list):
            raise ValueError("detections must be a list")
        dets = []
        for i, d in enumerate(obj["detections"]):
            try:
                dets.append(Detection.from_json(d, classes, f"detections[{i}]"))
            except UnknownClassError:
                if not drop_unknown:
                    raise
        pose = obj.get("pose")
        if pose is not None:
            if not isinstance(pose, list) or len(pose) != 3:
                raise ValueError("pose must be [x, y, phi]")
            x, y, phi = (json_number(v, f"pose[{k}]") for k, v in enumerate(pose))
            pose = (x, y, phi)
        return cls(seq, stamp, frame_id, tuple(dets), pose)


def parse_line(text: str, classes: Sequence[str] = CLASSES,
               drop_unknown: bool = False) -> ScanDetections:
    """One detections line (JSON text); ValueError says what is wrong."""
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not valid JSON: {exc.msg} (column {exc.colno})") from None
    except RecursionError:
        raise ValueError("not valid JSON: nested too deeply") from None
    return ScanDetections.from_json(obj, classes, drop_unknown)


def dumps_line(item: ScanDetections) -> str:
    """One JSON line (no trailing newline)."""
    return json.dumps(item.to_json(), separators=(", ", ": "), allow_nan=False)


def write_jsonl(fp: IO[str], items: Iterable[ScanDetections]) -> int:
    """Write one line per scan to an open text file; returns the number of lines."""
    n = 0
    for item in items:
        fp.write(dumps_line(item) + "\n")
        n += 1
    return n


def iter_lines(path: str | Path, classes: Sequence[str] = CLASSES, drop_unknown: bool = False,
               what: str = WHAT) -> Iterator[tuple[int, ScanDetections]]:
    """(line number, scan) of every line of a detections file, streamed (see the module doc);
    a bad line raises ``DetectionsFormatError("FILE:LINE: " + what + reason)``."""
    path = Path(path)
    for lineno, line in text_lines(path, DetectionsFormatError, what):
        if not line.strip():
            continue
        try:
            item = parse_line(line, classes, drop_unknown)
        except ValueError as exc:
            raise DetectionsFormatError(f"{path}:{lineno}: {what}{exc}") from None
        yield lineno, item


def read_jsonl(path: str | Path, classes: Sequence[str] = CLASSES,
               drop_unknown: bool = False) -> Iterator[ScanDetections]:
    """The scans of a detections file in order (`iter_lines`)."""
    for _, item in iter_lines(path, classes, drop_unknown):
        yield item
