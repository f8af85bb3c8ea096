"""Detections as JSON Lines: one line per scan, classes by name.

``{"seq": 17, "stamp": 1.31, "frame_id": "laser", "detections": [{"x": 2.1, "y": -0.4,
"score": 0.93, "class": "walker", "probs": {"wheelchair": 0.02, "walker": 0.88, ...}}]}``
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from drow_detect.data.text_lines import text_lines
from drow_detect.detector import Detection


@dataclass(frozen=True)
class ScanDetections:
    """The detections of one scan with the scan's identity (seq may be None)."""

    seq: int | None
    stamp: float
    frame_id: str
    detections: tuple[Detection, ...]

    def to_json(self) -> dict:
        return {"seq": self.seq, "stamp": self.stamp, "frame_id": self.frame_id,
                "detections": [d.to_json() for d in self.detections]}

    @classmethod
    def from_json(cls, d: dict) -> "ScanDetections":
        seq = d.get("seq")
        return cls(None if seq is None else int(seq), float(d["stamp"]), str(d["frame_id"]),
                   tuple(Detection.from_json(x) for x in d.get("detections", [])))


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


def read_jsonl(path: str | Path) -> Iterator[ScanDetections]:
    """Read a detections JSON Lines file (blank lines skipped); errors name the line."""
    path = Path(path)
    for lineno, line in text_lines(path, ValueError, "bad detections line: "):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
            if not isinstance(obj, dict):
                raise TypeError("a line must be a JSON object")
            item = ScanDetections.from_json(obj)
        except (ValueError, KeyError, TypeError, AttributeError, OverflowError) as exc:
            raise ValueError(f"{path}:{lineno}: bad detections line: {exc}") from None
        except RecursionError:
            raise ValueError(f"{path}:{lineno}: bad detections line: nested too "
                             f"deeply") from None
        yield item
