"""Detections JSON Lines parsing and the flat frame arrays (class scores, ignored classes)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from drow_detect.detections_io import parse_line
from tests.evaluation.eval_builders import annotations, dets
from evaluation.frames import DetArrays, EvalDataError, EvalFrames, read_detection_lines

GOOD = {"seq": 17, "stamp": 1.31, "frame_id": "laser", "detections": [
    {"x": 2.1, "y": -0.4, "score": 0.93, "class": "walker",
     "probs": {"wheelchair": 0.02, "walker": 0.88, "person": 0.03}}]}


def test_contract_line_parses():
    item = parse_line(json.dumps(GOOD))
    d = DetArrays.from_detections(item.detections)
    assert (item.seq, item.stamp, item.frame_id, d.cls) == (17, 1.31, "laser", ("walker",))
    np.testing.assert_allclose(d.xy, [[2.1, -0.4]])
    np.testing.assert_allclose(d.probs, [[0.02, 0.88, 0.03]])


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d.pop("stamp"), "missing key 'stamp'"),
    (lambda d: d.update(seq="17"), "seq must be an integer"),
    (lambda d: d["detections"][0].update(score=float("nan")), "score must be a finite number"),
    (lambda d: d["detections"][0].update(score=1.5), r"score must be in \[0, 1\]"),
    (lambda d: d["detections"][0].update({"class": "car"}), "has class 'car' not in"),
    (lambda d: d["detections"][0].pop("x"), "misses 'x'"),
    (lambda d: d["detections"][0].pop("class"), "misses 'class'"),
    (lambda d: d["detections"][0]["probs"].update(car=0.1), "probs has class 'car' not in"),
    (lambda d: d["detections"][0]["probs"].update(walker=-0.1), "probs.walker must be in"),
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
    # without probs a detection scores only for its own class
    np.testing.assert_allclose(fr.det_class_score, [[0.8 * 0.25, 0.8 * 0.75], [0.5, 0.0]])
    assert fr.gt_cls.tolist() == [1] and fr.gt_start.tolist() == [0, 1]
    np.testing.assert_allclose(fr.gt_xy, [[1.0, 0.0]], atol=1e-12)


# -- DROW csv stamps: each line checked as the DROW reader checks it ------------------------


def small_recording(tmp_path, n=6, annotated=(1, 3)):
    from drow_detect.data.drow_dataset import DrowRecordingWriter, read_recording
    from drow_detect.data.ground_truth import CLASSES, Annotations
    from drow_detect.scan import Scan
    with DrowRecordingWriter(tmp_path, "r") as w:
        for seq in range(n):
            ann = (Annotations(seq, {c: np.zeros((0, 2)) for c in CLASSES})
                   if seq in annotated else None)
            w.add(Scan.drow(np.full(450, 5.0), stamp=10.0 + 0.1 * seq, seq=seq),
                  (0.0, 0.0, 0.0), ann)
    return read_recording(tmp_path / "r.bag.csv")


def edit_csv_line(rec, lineno, edit):
    lines = rec.csv_path.read_text().splitlines()
    lines[lineno - 1] = edit(lines[lineno - 1])
    rec.csv_path.write_text("\n".join(lines) + "\n")


def test_drow_frames_stamps_from_a_good_csv(tmp_path):
    from evaluation.frames import drow_frames
    rec = small_recording(tmp_path)
    frames = drow_frames([rec])
    assert [f.seq for f in frames] == [1, 3]
    assert [f.stamp for f in frames] == [pytest.approx(10.1), pytest.approx(10.3)]


@pytest.mark.parametrize("keep", [0, 1, 2, 200, 449])
def test_truncated_csv_line_is_named_as_the_drow_reader_names_it(tmp_path, keep):
    from drow_detect.data.drow_dataset import DrowFormatError
    from evaluation.frames import drow_frames
    rec = small_recording(tmp_path)
    # line 4 is seq 3, an annotated scan: the old check blamed the annotations
    edit_csv_line(rec, 4, lambda ln: ",".join(ln.split(",")[:2 + keep]))
    want = f"{rec.csv_path}:4: expected seq, t and 450 ranges, got {keep} ranges"
    with pytest.raises(EvalDataError, match=re.escape(want) + "$"):
        drow_frames([rec])
    with pytest.raises(DrowFormatError) as reader:  # the same words as the DROW reader's
        list(rec.scans())
    assert str(reader.value) == want


def test_truncated_csv_line_of_an_unannotated_scan_is_an_error_too(tmp_path):
    from evaluation.frames import drow_frames
    rec = small_recording(tmp_path)
    edit_csv_line(rec, 3, lambda ln: ln[:40])  # seq 2, not annotated; cut mid-number
    with pytest.raises(EvalDataError, match=re.escape(f"{rec.csv_path}:3: expected seq, t and "
                                                      f"450 ranges, got ")):
        drow_frames([rec])


@pytest.mark.parametrize("edit, words", [
    (lambda ln: "x" + ln, "not a number"),
    (lambda ln: ln.replace(",", ",abc", 1), "not a number"),
    (lambda ln: ln.split(",", 1)[0] + ",inf," + ln.split(",", 2)[2], "timestamp is inf"),
    (lambda ln: ln[:-3] + "5?0", "not a number: a range contains '\\?'"),
    (lambda ln: "0," + ln.split(",", 1)[1], "seq 0 does not increase \\(previous 1\\)"),
])
def test_bad_csv_values_name_file_and_line(tmp_path, edit, words):
    from evaluation.frames import drow_frames
    rec = small_recording(tmp_path)
    edit_csv_line(rec, 3, edit)
    with pytest.raises(EvalDataError, match=re.escape(f"{rec.csv_path}:3: ") + words):
        drow_frames([rec])


def test_lines_written_by_drow_detect_parse_to_the_same_detections(tmp_path):
    # drow-eval reads with the one detections reader (drow_detect.detections_io, no torch):
    # whatever drow-detect writes, drow-eval reads back unchanged
    from drow_detect.detection import Detection
    from drow_detect.detections_io import ScanDetections, write_jsonl
    items = [ScanDetections(7, 12.5, "laser", (
                 Detection(1.5, -0.25, 0.875, "walker", {"wheelchair": 0.1, "walker": 0.8,
                                                         "person": 0.1}),
                 Detection(3.0, 2.0, 0.5, "person"))),
             ScanDetections(None, 13.0, "rear", ())]
    p = tmp_path / "d.jsonl"
    with p.open("w") as fp:
        write_jsonl(fp, items)
    got = list(read_detection_lines(p))
    assert [(g.seq, g.stamp, g.frame_id) for g in got] == [(7, 12.5, "laser"), (None, 13.0, "rear")]
    want = DetArrays.from_detections(items[0].detections)
    for a, b in ((got[0].dets.xy, want.xy), (got[0].dets.score, want.score),
                 (got[0].dets.probs, want.probs)):
        np.testing.assert_array_equal(a, b)
    assert got[0].dets.cls == want.cls and len(got[1].dets.score) == 0


def test_a_binary_detections_file_names_its_line(tmp_path):
    p = tmp_path / "d.jsonl"
    p.write_bytes((json.dumps(GOOD) + "\n").encode() + b"\xff\xfe\x00\x01\n")
    with pytest.raises(EvalDataError, match=re.escape(f"{p}:2: bad detections line: not UTF-8")):
        list(read_detection_lines(p))
