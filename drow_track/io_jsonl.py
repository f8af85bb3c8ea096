"""The tracker's JSON Lines: one line of tracks per scan (`track_record`, `read_tracks`), and
`ScanRecord`, one scan of the tracker's input (detections in the fixed frame, odom).

Detections files are read by `drow_detect.detections_io`, the one reader of that format; moving
their detections into odom (a line's `pose`) is `fusion.track_cli`'s job, the `drow-track`
command: drow_track takes odom-frame detections only. Errors name the file and the line.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from .types import Detection, Track, TrackStatus

FIXED_FRAME = "odom"
"""The frame tracks are in (odometry's)."""


class FormatError(ValueError):
    """A malformed tracks line; the message names the file and line number."""


@dataclass(frozen=True)
class ScanRecord:
    """One scan of the tracker's input: detections in the fixed frame, and the pose of the
    sensor's frame there if known."""

    seq: int
    stamp: float
    frame_id: str
    detections: list[Detection]
    pose: tuple[float, float, float] | None = None


def _text_lines(path: Path) -> Iterator[tuple[int, str]]:
    """(line number, line) of the non-blank lines; not UTF-8 is a `FormatError` at its line."""
    with path.open("rb") as f:
        for lineno, raw in enumerate(f, 1):
            try:
                line = raw.decode("utf-8")
            except UnicodeDecodeError:
                raise FormatError(f"{path}:{lineno}: not UTF-8 text (a binary or corrupt "
                                  f"file)") from None
            if line.strip():
                yield lineno, line


def track_record(seq: int, stamp: float, tracks: Iterable[Track]) -> dict:
    """A tracks line: one object per track, 4x4 covariance as row-major lists."""
    return {"seq": seq, "stamp": stamp, "frame_id": FIXED_FRAME, "tracks": [
        {"id": t.id, "x": float(t.state[0]), "y": float(t.state[1]), "vx": float(t.state[2]),
         "vy": float(t.state[3]), "cov": t.covariance.tolist(), "class": t.class_name,
         "class_probs": dict(t.class_probs), "confidence": t.confidence, "status": t.status.value,
         "age": t.age, "hits": t.hits, "misses": t.misses, "last_seen": t.last_seen}
        for t in tracks]}


def write_jsonl(f: TextIO, record: dict) -> None:
    """One compact JSON line."""
    f.write(json.dumps(record, separators=(",", ":")) + "\n")


def read_tracks(path: str | Path) -> list[dict]:
    """The records of a tracks JSON Lines file (for plots, `drow-eval static-tracks` and
    tests), checked: a finite `stamp` per line, and per track an integer `id`, finite `x` and
    `y` and a known `status`; an error names the file, the line and the field. An empty file
    is an error too (no scan to count over)."""
    path = Path(path)
    out = []
    statuses = {s.value for s in TrackStatus}
    for lineno, line in _text_lines(path):
        where = f"{path}:{lineno}"
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise FormatError(f"{where}: not valid JSON: {exc.msg}") from None
        except RecursionError:
            raise FormatError(f"{where}: not valid JSON: nested too deeply") from None
        if not isinstance(rec, dict) or not isinstance(rec.get("tracks"), list):
            raise FormatError(f"{where}: line must be an object with a 'tracks' list")
        _finite(rec.get("stamp"), f"{where}: 'stamp'")
        for i, t in enumerate(rec["tracks"]):
            at = f"{where}: tracks[{i}]"
            if not isinstance(t, dict):
                raise FormatError(f"{at} must be an object")
            if type(t.get("id")) is not int:
                raise FormatError(f"{at}.id must be an integer, got {t.get('id')!r}")
            for key in ("x", "y"):
                _finite(t.get(key), f"{at}.{key}")
            if t.get("status") not in statuses:
                raise FormatError(f"{at}.status must be one of {sorted(statuses)}, got "
                                  f"{t.get('status')!r}")
        out.append(rec)
    if not out:
        raise FormatError(f"{path}: no tracks lines (an empty file)")
    return out


def _finite(v: object, where: str) -> None:
    """As `drow_detect.detection.json_number`, which this package may not import."""
    try:
        ok = type(v) in (int, float) and math.isfinite(v)
    except OverflowError:  # an integer beyond the float range
        raise FormatError(f"{where} must be a finite number, got an integer of "
                          f"{len(str(abs(v)))} digits") from None
    if not ok:
        raise FormatError(f"{where} must be a finite number, got {v!r}")
