"""JSON Lines in and out: detections (as drow-detect writes them) and tracks.

Detections line: {"seq", "stamp", "frame_id", "detections": [{"x", "y", "score", "class",
"probs"}], optional "pose": [x, y, phi]} -- the pose of frame_id in the fixed frame (odom);
with it the detections are moved into odom, without it they are taken as already there.
Errors name the file and the line.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from .types import Detection, Track

FIXED_FRAME = "odom"


class FormatError(ValueError):
    """A malformed line; the message names the file and line number."""


@dataclass(frozen=True)
class ScanRecord:
    """One input line: detections in the fixed frame, and the sensor position there if known."""

    seq: int
    stamp: float
    frame_id: str
    detections: list[Detection]
    pose: tuple[float, float, float] | None = None


def _num(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ValueError(f"{where} must be a finite number, got {v!r}")
    try:
        x = float(v)
    except OverflowError:  # an integer beyond the float range
        raise ValueError(f"{where} must be a finite number, got an integer of "
                         f"{len(str(abs(v)))} digits") from None
    if not math.isfinite(x):
        raise ValueError(f"{where} must be a finite number, got {v!r}")
    return x


def _parse_detection(d: Any, i: int, classes: Sequence[str], drop_unknown: bool) -> Detection | None:
    if not isinstance(d, dict):
        raise ValueError(f"detections[{i}] must be an object")
    for key in ("x", "y", "score"):
        if key not in d:
            raise ValueError(f"detections[{i}] misses '{key}'")
    x = _num(d["x"], f"detections[{i}].x")
    y = _num(d["y"], f"detections[{i}].y")
    score = _num(d["score"], f"detections[{i}].score")
    if not 0.0 <= score <= 1.0:
        raise ValueError(f"detections[{i}].score must be in [0, 1], got {score}")
    probs = d.get("probs", {})
    if not isinstance(probs, dict):
        raise ValueError(f"detections[{i}].probs must be an object")
    cls = d.get("class")
    names = list(probs) + ([cls] if cls is not None else [])
    unknown = [n for n in names if n not in classes]
    if unknown:
        if drop_unknown:
            return None
        raise ValueError(f"detections[{i}] has class '{unknown[0]}' not in the configured classes {list(classes)}")
    p = {k: _num(v, f"detections[{i}].probs.{k}") for k, v in probs.items()}
    if cls is None and p:
        cls = max(p, key=p.__getitem__)
    elif cls is not None and not p:
        p = {cls: 1.0}  # a class without probabilities: that class (not a uniform tie)
    return Detection(x, y, score, p, cls)


def to_fixed_frame(dets: list[Detection], pose: tuple[float, float, float]) -> list[Detection]:
    """Move detections by pose (x, y, phi) of their frame in the fixed frame: p' = t + R(phi) p."""
    px, py, phi = pose
    c, s = math.cos(phi), math.sin(phi)
    return [Detection(px + c * d.x - s * d.y, py + s * d.x + c * d.y, d.score, d.probs, d.cls)
            for d in dets]


def parse_scan_line(text: str, classes: Sequence[str], drop_unknown: bool = False,
                    assume_fixed: bool = False) -> ScanRecord:
    """One detections line into a ScanRecord in the fixed frame (ValueError on bad content).

    Detections in another frame than the fixed one need the line's `pose` of that frame;
    without it the line is refused unless `assume_fixed` (a sensor that never moved).
    """
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not valid JSON: {exc.msg} (column {exc.colno})") from None
    except RecursionError:
        raise ValueError("not valid JSON: nested too deeply") from None
    if not isinstance(obj, dict):
        raise ValueError("line must be a JSON object")
    for key in ("seq", "stamp", "detections"):
        if key not in obj:
            raise ValueError(f"missing key '{key}'")
    seq = obj["seq"]
    if isinstance(seq, bool) or not isinstance(seq, int):
        raise ValueError(f"seq must be an integer, got {seq!r}")
    stamp = _num(obj["stamp"], "stamp")
    frame_id = obj.get("frame_id", FIXED_FRAME)
    if not isinstance(frame_id, str):
        raise ValueError("frame_id must be a string")
    if not isinstance(obj["detections"], list):
        raise ValueError("detections must be a list")
    dets = [_parse_detection(d, i, classes, drop_unknown) for i, d in enumerate(obj["detections"])]
    dets = [d for d in dets if d is not None]
    pose = obj.get("pose")
    if pose is not None:
        if not isinstance(pose, list) or len(pose) != 3:
            raise ValueError("pose must be [x, y, phi]")
        pose = tuple(_num(v, f"pose[{k}]") for k, v in enumerate(pose))
        dets = to_fixed_frame(dets, pose)
    elif frame_id != FIXED_FRAME and not assume_fixed:
        raise ValueError(
            f"detections are in frame '{frame_id}' and the line has no 'pose' of that frame in "
            f"'{FIXED_FRAME}'; tracking must happen in the fixed frame (add the pose, or pass "
            f"--assume-fixed-frame if the sensor never moved)")
    return ScanRecord(seq, stamp, frame_id, dets, pose)


def iter_detections(
    path: str | Path, classes: Sequence[str], drop_unknown: bool = False,
    assume_fixed: bool = False,
) -> Iterator[ScanRecord]:
    """The scans of a detections JSON Lines file in order, streamed: every good line is yielded
    before a bad one raises `FormatError` (file:line). Blank lines are skipped; text that is not
    UTF-8 (a binary file) is a bad line."""
    path = Path(path)
    for lineno, line in _text_lines(path):
        try:
            yield parse_scan_line(line, classes, drop_unknown, assume_fixed)
        except ValueError as exc:
            raise FormatError(f"{path}:{lineno}: {exc}") from None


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


def read_detections(
    path: str | Path, classes: Sequence[str], drop_unknown: bool = False,
    assume_fixed: bool = False,
) -> list[ScanRecord]:
    """All scans of a detections JSON Lines file (`iter_detections`)."""
    return list(iter_detections(path, classes, drop_unknown, assume_fixed))


def detection_record(seq: int, stamp: float, dets: Iterable[Detection], frame_id: str = FIXED_FRAME,
                     pose: Sequence[float] | None = None) -> dict:
    """A detections line as drow-detect writes it."""
    rec: dict[str, Any] = {"seq": seq, "stamp": stamp, "frame_id": frame_id, "detections": [
        {"x": d.x, "y": d.y, "score": d.score,
         "class": d.cls if d.cls is not None else (max(d.probs, key=d.probs.__getitem__) if d.probs else None),
         "probs": dict(d.probs)} for d in dets]}
    if pose is not None:
        rec["pose"] = [float(v) for v in pose]
    return rec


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
    """The records of a tracks JSON Lines file (for plots and tests)."""
    path = Path(path)
    out = []
    for lineno, line in _text_lines(path):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError as exc:
            raise FormatError(f"{path}:{lineno}: not valid JSON: {exc.msg}") from None
        except RecursionError:
            raise FormatError(f"{path}:{lineno}: not valid JSON: nested too deeply") from None
        if not isinstance(rec, dict) or not isinstance(rec.get("tracks"), list):
            raise FormatError(f"{path}:{lineno}: line must be an object with a 'tracks' list")
        out.append(rec)
    return out
