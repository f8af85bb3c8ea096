"""Detections JSON Lines parsing and the flat frame arrays (class scores, ignored classes)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from tests.evaluation.eval_builders import annotations, dets
from evaluation.frames import EvalDataError, EvalFrames, parse_detections_line, read_detection_lines

GOOD = {"seq": 17, "stamp": 1.31, "frame_id": "laser", "detections": [
    {"x": 2.1, "y": -0.4, "score": 0.93, "class": "walker",
     "probs": {"wheelchair": 0.02, "walker": 0.88, "person": 0.03}}]}


def test_contract_line_parses():
    seq, stamp, fid, d = parse_detections_line(json.dumps(GOOD))
    assert (seq, stamp, fid, d.cls) == (17, 1.31, "laser", ("walker",))
    np.testing.assert_allclose(d.xy, [[2.1, -0.4]])
    np.testing.assert_allclose(d.probs, [[0.02, 0.88, 0.03]])


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d.pop("stamp"), "missing 'stamp'"),
    (lambda d: d.update(seq="17"), "seq must be an integer"),
    (lambda d: d["detections"][0].update(score=float("nan")), "not JSON|not finite"),
    (lambda d: d["detections"][0].update({"class": "car"}), "unknown class 'car'"),
    (lambda d: d["detections"][0].pop("x"), "missing 'x'"),
    (lambda d: d["detections"][0]["probs"].update(car=0.1), "probs has unknown class"),
    (lambda d: d.update(detections={}), "must be a list"),
])
def test_malformed_lines_name_file_and_line(tmp_path, mutate, words):
    bad = json.loads(json.dumps(GOOD))
    mutate(bad)
    p = tmp_path / "d.jsonl"
    p.write_text(json.dumps(GOOD) + "\n\n" + json.dumps(bad) + "\n")
    where = re.escape(f"{p}:3: bad detections line: ")
    with pytest.raises(EvalDataError, match=where + f".*({words})"):
        list(read_detection_lines(p))


def test_folder_of_files_is_read_in_name_order(tmp_path):
    (tmp_path / "b.jsonl").write_text(json.dumps({**GOOD, "seq": 2}) + "\n")
    (tmp_path / "a.jsonl").write_text(json.dumps({**GOOD, "seq": 1}) + "\n")
    assert [ln.seq for ln in read_detection_lines(tmp_path)] == [1, 2]


def test_class_scores_and_ignored_classes():
    ann = annotations(0, {"walker": [(1.0, 0.0)]})
    d = dets((1.0, 0.0, 0.8, "walker", {"wheelchair": 0.1, "walker": 0.3}),  # joint values
             (2.0, 0.0, 0.5, "wheelchair"),                                  # no probs
             (3.0, 0.0, 0.9, "person", {"person": 1.0}))                     # not evaluated
    fr = EvalFrames.build(("wheelchair", "walker"), [("x", ann, d)])
    assert fr.det_cls.tolist() == [1, 0] and fr.det_score.tolist() == [0.8, 0.5]
    np.testing.assert_allclose(fr.det_class_score, [[0.8 * 0.25, 0.8 * 0.75], [0.5, 0.5]])
    assert fr.gt_cls.tolist() == [1] and fr.gt_start.tolist() == [0, 1]
    np.testing.assert_allclose(fr.gt_xy, [[1.0, 0.0]], atol=1e-12)
