"""The one detections JSON Lines reader (`drow_detect.detections_io`): what it takes, what it
refuses (at file:line), and that it, the tracker's and the evaluation's readers need no torch."""

import json
import math
import re
import subprocess
import sys

import pytest

from drow_detect.detection import Detection
from drow_detect.detections_io import (FIXED_FRAME, DetectionsFormatError, ScanDetections,
                                       dumps_line, iter_lines, parse_line, read_jsonl)

GOOD = {"seq": 3, "stamp": 2.5, "frame_id": "laser", "detections": [
    {"x": 1.0, "y": -2.0, "score": 0.75, "class": "person", "probs": {"person": 0.5}}]}


def test_reading_detections_needs_no_torch():
    code = ("import sys, drow_detect.detections_io, drow_detect.poses, fusion.track_cli, "
            "evaluation.frames; assert 'torch' not in sys.modules, 'torch was imported'")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_a_good_line_and_its_defaults():
    item = parse_line(json.dumps(GOOD))
    assert item == ScanDetections(3, 2.5, "laser",
                                  (Detection(1.0, -2.0, 0.75, "person", {"person": 0.5}),))
    assert item.pose is None
    # seq may be null (MCAP scans have none); no frame_id: the fixed frame; no probs: none
    bare = parse_line('{"seq": null, "stamp": 1, "detections": '
                      '[{"x": 0, "y": 0, "score": 1, "class": "walker"}]}')
    assert (bare.seq, bare.stamp, bare.frame_id) == (None, 1.0, FIXED_FRAME)
    assert bare.detections[0].probs == {} and isinstance(bare.detections[0].x, float)
    posed = parse_line(json.dumps({**GOOD, "pose": [1, 2, 0.5]}))
    assert posed.pose == (1.0, 2.0, 0.5)
    assert parse_line(dumps_line(posed)) == posed


@pytest.mark.parametrize("change, words", [
    ({"seq": "3"}, "seq must be an integer or null, got '3'"),
    ({"seq": True}, "seq must be an integer or null, got True"),
    ({"stamp": "2.5"}, "stamp must be a finite number, got '2.5'"),
    ({"stamp": None}, "stamp must be a finite number, got None"),
    ({"frame_id": 5}, "frame_id must be a string, got 5"),
    ({"detections": {}}, "detections must be a list"),
    ({"pose": [1, 2]}, r"pose must be \[x, y, phi\]"),
    ({"pose": [1, 2, "0"]}, r"pose\[2\] must be a finite number"),
    ({"detections": [5]}, r"detections\[0\] must be an object"),
    ({"detections": [{"x": "1", "y": 0, "score": 0.5, "class": "person"}]},
     r"detections\[0\]\.x must be a finite number, got '1'"),
    ({"detections": [{"x": 1, "y": False, "score": 0.5, "class": "person"}]},
     r"detections\[0\]\.y must be a finite number, got False"),
    ({"detections": [{"x": 1, "y": 0, "score": -0.1, "class": "person"}]},
     r"detections\[0\]\.score must be in \[0, 1\], got -0.1"),
    ({"detections": [{"x": 1, "y": 0, "score": 0.5}]}, r"detections\[0\] misses 'class'"),
    ({"detections": [{"x": 1, "y": 0, "score": 0.5, "class": None}]},
     r"detections\[0\]\.class must be a string, got None"),
    ({"detections": [{"x": 1, "y": 0, "score": 0.5, "class": "person", "probs": [0.5]}]},
     r"detections\[0\]\.probs must be an object"),
    ({"detections": [{"x": 1, "y": 0, "score": 0.5, "class": "person", "probs": None}]},
     r"detections\[0\]\.probs must be an object"),
    ({"detections": [{"x": 1, "y": 0, "score": 0.5, "class": "person",
                      "probs": {"person": 1.5}}]},
     r"detections\[0\]\.probs\.person must be in \[0, 1\], got 1.5"),
])
def test_bad_values_are_refused_at_their_line(tmp_path, change, words):
    p = tmp_path / "d.jsonl"
    p.write_text(json.dumps(GOOD) + "\n\n" + json.dumps({**GOOD, **change}) + "\n")
    got = []
    with pytest.raises(DetectionsFormatError,
                       match="^" + re.escape(f"{p}:3: bad detections line: ") + words):
        for lineno, item in iter_lines(p):
            got.append(lineno)
    assert got == [1]


def test_unknown_classes_are_errors_or_dropped(tmp_path):
    line = {**GOOD, "detections": [
        {"x": 1, "y": 0, "score": 0.5, "class": "dog"},
        {"x": 2, "y": 0, "score": 0.5, "class": "person", "probs": {"cat": 0.2}},
        {"x": 3, "y": 0, "score": 0.5, "class": "walker"}]}
    with pytest.raises(ValueError, match=re.escape(
            "detections[0] has class 'dog' not in the configured classes")):
        parse_line(json.dumps(line))
    assert [d.x for d in parse_line(json.dumps(line), drop_unknown=True).detections] == [3.0]
    # the configured set decides: a walker is unknown to a person-only reader
    with pytest.raises(ValueError, match=re.escape("detections[2] has class 'walker'")):
        parse_line(json.dumps(line), ("person", "dog", "cat"))
    assert [d.x for d in parse_line(json.dumps(line), ("person", "dog", "cat"),
                                    drop_unknown=True).detections] == [1.0, 2.0]
    # a dropped detection is still checked: a bad number is an error, not a silent drop
    bad = {**GOOD, "detections": [{"x": math.nan, "y": 0, "score": 0.5, "class": "dog"}]}
    with pytest.raises(ValueError, match=re.escape("detections[0].x must be a finite number")):
        parse_line(json.dumps(bad), drop_unknown=True)


def test_read_jsonl_streams_good_lines_before_the_bad_one(tmp_path):
    p = tmp_path / "d.jsonl"
    p.write_text(json.dumps(GOOD) + "\n" + json.dumps({**GOOD, "seq": 4}) + "\n{oops\n")
    got = []
    with pytest.raises(ValueError, match=re.escape(
            f"{p}:3: bad detections line: not valid JSON: Expecting property name enclosed in "
            f"double quotes (column 2)")):
        for item in read_jsonl(p):
            got.append(item.seq)
    assert got == [3, 4]
    with pytest.raises(DetectionsFormatError, match=re.escape(f"{p}:3: not valid JSON")):
        list(iter_lines(p, what=""))
