"""Properties of the one detections JSON Lines reader, `drow_detect.detections_io` (`iter_lines`,
`read_jsonl`), and of its two users: the tracker's input (`fusion.track_cli.iter_detections` /
`read_detections`, lines in the fixed frame) and the evaluation's (`evaluation.frames.
read_detection_lines`).

On any lines (random JSON values, random text, random bytes, a good file truncated or with
flipped bytes) the tracker's reader raises nothing but `DetectionsFormatError` (a ValueError whose
message starts with ``file:line:``, the first bad line), after yielding every good line before it
in order; what it yields has an integer seq, a finite stamp, and detections with finite
positions, scores and class probabilities in [0, 1] and a configured class. The detector-side and
the evaluation's readers deliver the same lines and fail at the same line. Good lines round-trip.
"""

from __future__ import annotations

import json
import math
import re
import tempfile
from pathlib import Path

import pytest
from hypothesis import event
from hypothesis import strategies as st

from drow_detect.detection import Detection as LaserDetection
from drow_detect.detections_io import (DetectionsFormatError, ScanDetections, dumps_line,
                                       parse_line, read_jsonl)
from drow_track.io_jsonl import write_jsonl
from drow_track.types import Detection
from evaluation.frames import EvalDataError, read_detection_lines
from fusion.track_cli import iter_detections, read_detections, tracker_scan
from tests.property.twice import fast_and_slow
from tests.track_input import detection_record

CLASSES = ("wheelchair", "walker", "person")
KEYS = ["seq", "stamp", "frame_id", "detections", "pose", "x", "y", "score", "class", "probs",
        *CLASSES]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(-10**400, 10**400), st.floats(),
    st.floats(0, 1), st.text(max_size=8), st.sampled_from(["odom", "laser", *CLASSES]))
json_values = st.recursive(
    scalars, lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.one_of(st.sampled_from(KEYS), st.text(max_size=5)), inner,
                        max_size=6)),
    max_leaves=25)


@st.composite
def detection_dicts(draw: st.DrawFn) -> dict:
    """Mostly well-formed detections, some fields of the wrong kind."""
    good = {"x": draw(st.floats(-50, 50)), "y": draw(st.floats(-50, 50)),
            "score": draw(st.floats(0, 1))}
    if draw(st.booleans()):
        good["class"] = draw(st.sampled_from(CLASSES))
    if draw(st.booleans()):
        good["probs"] = draw(st.dictionaries(st.sampled_from(CLASSES), st.floats(0, 1)))
    if draw(st.integers(0, 4)) == 0:
        good[draw(st.sampled_from(["x", "y", "score", "class", "probs"]))] = draw(json_values)
    return good


@st.composite
def scan_objects(draw: st.DrawFn) -> object:
    """A line's JSON value: a plausible scan line (maybe one bad field) or any JSON value."""
    if draw(st.integers(0, 3)) == 0:
        return draw(json_values)
    obj = {"seq": draw(st.integers(-5, 10**6)), "stamp": draw(st.floats(0, 1e9)),
           "frame_id": draw(st.sampled_from(["odom", "laser"])),
           "detections": draw(st.lists(detection_dicts(), max_size=4))}
    if draw(st.booleans()):
        obj["pose"] = draw(st.lists(st.floats(-100, 100), min_size=3, max_size=3))
    if draw(st.integers(0, 3)) == 0:
        obj[draw(st.sampled_from(["seq", "stamp", "frame_id", "detections", "pose"]))] = draw(
            json_values)
    if draw(st.integers(0, 7)) == 0:
        del obj[draw(st.sampled_from(sorted(obj)))]
    return obj


def _dump(obj: object) -> str:
    try:
        return json.dumps(obj)  # NaN and Infinity as JSON's extension, as Python writes them
    except ValueError:  # an integer of more than 4300 digits
        return "0" * 5000


def _line_ok(text: str, assume_fixed: bool) -> bool:
    """Whether the tracker takes this line: the one reader's checks, then the tracker's own."""
    try:
        tracker_scan(parse_line(text, CLASSES), assume_fixed)
    except ValueError:
        return False
    return True


def _check_records(records: list) -> None:
    for rec in records:
        assert isinstance(rec.seq, int) and not isinstance(rec.seq, bool)
        assert isinstance(rec.stamp, float) and math.isfinite(rec.stamp)
        assert isinstance(rec.frame_id, str)
        if rec.pose is not None:
            assert len(rec.pose) == 3 and all(math.isfinite(v) for v in rec.pose)
        for d in rec.detections:
            assert math.isfinite(d.x) and math.isfinite(d.y) and 0.0 <= d.score <= 1.0
            assert d.cls is None or d.cls in CLASSES
            assert set(d.probs) <= set(CLASSES)
            assert all(math.isfinite(p) and 0.0 <= p <= 1.0 for p in d.probs.values())


def _read_all(path: Path, assume_fixed: bool) -> tuple[list, DetectionsFormatError | None]:
    got, err = [], None
    try:
        for rec in iter_detections(path, CLASSES, assume_fixed=assume_fixed):
            got.append(rec)
    except DetectionsFormatError as exc:
        err = exc
    return got, err


def _other_readers_agree(path: Path) -> None:
    """The detector-side reader and the evaluation's deliver the same lines, and fail (naming
    the line) at the same line."""
    det, det_err = [], None
    try:
        det.extend(read_jsonl(path))
    except ValueError as exc:
        assert re.match(rf"{re.escape(str(path))}:\d+: bad detections line: ", str(exc))
        det_err = str(exc)
    ev, ev_err = [], None
    try:
        ev.extend(read_detection_lines(path))
    except EvalDataError as exc:
        ev_err = str(exc)
    assert ev_err == det_err
    assert [(x.seq, x.stamp, x.frame_id, len(x.detections)) for x in det] == [
        (x.seq, x.stamp, x.frame_id, len(x.dets.score)) for x in ev]


def check_json_lines(objs: list, blank_every: int, assume_fixed: bool) -> None:
    """Lines of random JSON values: every good line before the first bad one is delivered, in
    order, then a DetectionsFormatError at exactly that line."""
    lines = [_dump(o) for o in objs]
    text_lines = []
    for i, line in enumerate(lines):
        if blank_every and i % blank_every == 0:
            text_lines.append("   ")
        text_lines.append(line)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.jsonl"
        path.write_text("".join(t + "\n" for t in text_lines))
        got, err = _read_all(path, assume_fixed)
        _check_records(got)
        first_bad = next((i for i, t in enumerate(text_lines)
                          if t.strip() and not _line_ok(t, assume_fixed)), None)
        good_before = [t for t in text_lines[:first_bad] if t.strip()]
        assert len(got) == len(good_before)
        assert [r.seq for r in got] == [json.loads(t)["seq"] for t in good_before]
        if first_bad is None:
            assert err is None
            assert read_detections(path, CLASSES, assume_fixed=assume_fixed) == got
        else:
            event("FormatError")
            assert err is not None and str(err).startswith(f"{path}:{first_bad + 1}: ")
        _other_readers_agree(path)


test_detections_reader_json_values, test_detections_reader_json_values_slow = fast_and_slow(
    st.lists(scan_objects(), min_size=0, max_size=6), st.integers(0, 3), st.booleans(),
    fast=60,
)(check_json_lines)


def check_random_bytes(data: bytes) -> None:
    """Any bytes: DetectionsFormatError naming a line, or records that are well formed."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.jsonl"
        path.write_bytes(data)
        got, err = _read_all(path, assume_fixed=True)
        _check_records(got)
        if err is not None:
            m = re.match(rf"{re.escape(str(path))}:(\d+): ", str(err))
            assert m and 1 <= int(m.group(1)) <= data.count(b"\n") + 1
            assert len(got) < int(m.group(1))
        _other_readers_agree(path)


test_detections_reader_random_bytes, test_detections_reader_random_bytes_slow = fast_and_slow(
    st.one_of(st.binary(max_size=300),
              st.text(max_size=300).map(lambda t: t.encode("utf-8", "surrogatepass")),
              st.lists(json_values.map(_dump), max_size=5).map(
                  lambda ls: "\n".join(ls).encode())),
    fast=60,
)(check_random_bytes)


good_detections = st.builds(
    Detection, st.floats(-50, 50), st.floats(-50, 50), st.floats(0, 1),
    st.dictionaries(st.sampled_from(CLASSES), st.floats(0, 1), min_size=1))


def check_damaged_good_file(records: list, damage: tuple[str, int, int]) -> None:
    """A file the tracker's writer wrote round-trips; truncated or with a flipped byte, every line
    before the damaged one still comes back exactly, before any error."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "d.jsonl"
        with path.open("w") as f:
            for k, dets in enumerate(records):
                write_jsonl(f, detection_record(k, 0.1 * k, dets))
        data = path.read_bytes()
        back = read_detections(path, CLASSES)
        assert [r.seq for r in back] == list(range(len(records)))
        for rec, dets in zip(back, records):
            assert rec.detections == [Detection(d.x, d.y, d.score, d.probs,
                                                max(d.probs, key=d.probs.__getitem__))
                                      for d in dets]
        kind, at, xor = damage
        if not data:
            return
        at %= len(data) + (kind == "truncate")
        if kind == "truncate":
            damaged = data[:at]
        else:
            b = bytearray(data)
            b[at] ^= xor
            damaged = bytes(b)
        path.write_bytes(damaged)
        intact = data[:at].count(b"\n")  # lines wholly before the damage
        got, err = _read_all(path, assume_fixed=False)
        _check_records(got)
        assert got[:intact] == back[:intact]
        if err is not None:
            assert len(got) >= intact
            event("FormatError")


test_detections_reader_damaged_file, test_detections_reader_damaged_file_slow = fast_and_slow(
    st.lists(st.lists(good_detections, max_size=4), max_size=5),
    st.tuples(st.sampled_from(["truncate", "flip"]), st.integers(0, 10**6),
              st.integers(1, 255)),
    fast=60,
)(check_damaged_good_file)


@pytest.mark.parametrize("line, msg", [
    ('{"seq": 1, "stamp": 1' + "0" * 400 + ', "detections": []}',
     "stamp must be a finite number, got an integer of 401 digits"),
    ('{"seq": 1, "stamp": 0, "detections": [{"x": 0, "y": 0, "score": 0.5, "probs": '
     '{"person": 1' + "0" * 400 + "}}]}",
     "detections[0].probs.person must be a finite number, got an integer of 401 digits"),
    ("[" * 5000, "not valid JSON: nested too deeply"),
])
def test_values_beyond_float_or_nesting_are_format_errors(tmp_path, line, msg):
    """Found by the properties above: a huge integer raised OverflowError, deep nesting
    RecursionError; both are now a DetectionsFormatError at the line."""
    path = tmp_path / "d.jsonl"
    path.write_text('{"seq": 0, "stamp": 0.0, "detections": []}\n' + line + "\n")
    with pytest.raises(DetectionsFormatError, match=re.escape(f"{path}:2: {msg}")):
        read_detections(path, CLASSES)
    assert [r.seq for r in _read_all(path, False)[0]] == [0]


@pytest.mark.parametrize("line", ["[1, 2]", '"text"', '{"stamp": 1' + "0" * 400 + "}",
                                  "[" * 5000, '{"stamp": 0, "frame_id": "l", "detections": '
                                  '[{"x": 0, "y": 0, "score": 1, "class": "walker", '
                                  '"probs": [1]}]}'])
def test_detector_side_reader_errors_name_the_line(tmp_path, line):
    """Found by the properties above: `read_jsonl` let AttributeError, OverflowError and
    RecursionError through; they are now ValueErrors naming file:line."""
    path = tmp_path / "d.jsonl"
    path.write_text(line + "\n")
    with pytest.raises(ValueError, match=re.escape(f"{path}:1: bad detections line: ")):
        list(read_jsonl(path))


finite = st.floats(-1e6, 1e6, allow_nan=False)
unit = st.floats(0, 1)
laser_detections = st.builds(
    LaserDetection, finite, finite, unit, st.sampled_from(CLASSES),
    st.dictionaries(st.sampled_from(CLASSES), unit))
scan_items = st.builds(
    ScanDetections, st.one_of(st.none(), st.integers(-10**6, 10**6)), finite,
    st.sampled_from(["laser", "odom", "/front/scan"]),
    st.lists(laser_detections, max_size=5).map(tuple),
    st.one_of(st.none(), st.tuples(finite, finite, st.floats(-10, 10))))


def check_one_schema_round_trip(item: ScanDetections, unknown_at: int) -> None:
    """What the one writer writes, the one reader reads back equal (seq null and the optional
    pose included); a detection of an unknown class is an error naming it, or dropped alone."""
    assert parse_line(dumps_line(item)) == item
    obj = item.to_json()
    at = unknown_at % (len(obj["detections"]) + 1)
    obj["detections"].insert(at, {"x": 0.0, "y": 0.0, "score": 0.5, "class": "dog"})
    text = json.dumps(obj)
    with pytest.raises(ValueError, match=re.escape(f"detections[{at}] has class 'dog' not in")):
        parse_line(text)
    assert parse_line(text, drop_unknown=True) == item


test_one_schema_round_trip, test_one_schema_round_trip_slow = fast_and_slow(
    scan_items, st.integers(0, 10), fast=60,
)(check_one_schema_round_trip)
