import json

import numpy as np
import pytest

from drow_detect.data.drow_dataset import (DrowFormatError, DrowRecordingWriter, read_recording,
                                           read_split)
from drow_detect.data.ground_truth import Annotations, GtFrame, GtObject
from drow_detect.scan import DROW_N_BEAMS, DROW_NO_RETURN, Scan


def _scans(n, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        r = np.round(rng.uniform(0.5, 20.0, DROW_N_BEAMS), 3)
        r[rng.integers(0, DROW_N_BEAMS, 20)] = np.nan  # no returns
        r[0] = np.inf
        out.append(Scan.drow(r, stamp=100.0 + i / 13.0, seq=10 + i))
    return out


def _write(tmp_path, scans, annotate=lambda i: i % 2 == 0):
    with DrowRecordingWriter(tmp_path / "train", "rec-a") as w:
        for i, s in enumerate(scans):
            ann = None
            if annotate(i):
                objs = [GtObject(1, "wheelchair", 2.0, 1.0), GtObject(2, "walker", 3.0, -1.0)]
                ann = Annotations.from_objects(s.seq, objs if i % 4 == 0 else [])
            gt = GtFrame(s.seq, s.stamp, (GtObject(1, "wheelchair", 2.0, 1.0, 0.5, 0.0),))
            w.add(s, odom=(0.1 * i, 0.0, 0.01 * i), annotations=ann, gt=gt)
    return tmp_path / "train"


def test_round_trip_scans_annotations_odometry_ground_truth(tmp_path):
    scans = _scans(6)
    split = _write(tmp_path, scans)
    names = sorted(p.name for p in split.iterdir())
    assert names == ["rec-a.bag.csv", "rec-a.bag.gt.jsonl", "rec-a.bag.odom2", "rec-a.bag.wa",
                     "rec-a.bag.wc", "rec-a.bag.wp"]
    first = (split / "rec-a.bag.csv").read_text().splitlines()[0].split(",")
    assert len(first) == 452 and first[0] == "10" and first[2] == f"{DROW_NO_RETURN:.3f}"
    [rec] = read_split(split)
    assert rec.stem == "rec-a" and rec.missing == []
    back = list(rec.scans())
    assert len(back) == 6
    for a, b in zip(scans, back):
        assert a.seq == b.seq and a.stamp == pytest.approx(b.stamp, abs=1e-6)
        np.testing.assert_array_equal(a.valid, b.valid)
        np.testing.assert_allclose(a.ranges[a.valid], b.ranges[b.valid], atol=5e-4)
    # annotated: 0, 2, 4; 0 and 4 with objects, 2 an annotated *empty* scan
    assert sorted(rec.annotations) == [10, 12, 14]
    a0 = rec.annotations[10]
    np.testing.assert_allclose(a0.xy("wheelchair"), [[2.0, 1.0]], atol=1e-5)
    np.testing.assert_allclose(a0.xy("walker"), [[3.0, -1.0]], atol=1e-5)
    assert a0.centres["person"].shape == (0, 2)
    assert all(v.shape == (0, 2) for v in rec.annotations[12].centres.values())
    assert 11 not in rec.annotations  # unannotated is not the same as annotated-empty
    assert [s.seq for s, _ in rec.annotated_scans()] == [10, 12, 14]
    np.testing.assert_allclose(rec.odometry[:, 0], np.arange(10, 16))
    np.testing.assert_allclose(rec.odometry[3, 2:], [0.3, 0.0, 0.03])
    gts = list(rec.ground_truth())
    assert gts[2] == GtFrame(12, scans[2].stamp, (GtObject(1, "wheelchair", 2.0, 1.0, 0.5, 0.0),))


def test_ground_truth_line_format(tmp_path):
    split = _write(tmp_path, _scans(1))
    line = json.loads((split / "rec-a.bag.gt.jsonl").read_text().splitlines()[0])
    assert line == {"seq": 10, "t": pytest.approx(100.0), "objects": [
        {"id": 1, "class": "wheelchair", "x": 2.0, "y": 1.0, "vx": 0.5, "vy": 0.0}]}


def test_missing_wp_and_odom_are_allowed_and_reported(tmp_path):
    split = _write(tmp_path, _scans(3))
    (split / "rec-a.bag.wp").unlink()
    (split / "rec-a.bag.odom2").unlink()
    rec = read_recording(split / "rec-a.bag.csv")
    assert rec.missing == ["rec-a.bag.wp", "rec-a.bag.odom2"]
    assert rec.odometry is None and "person" not in rec.annotations[10].centres


@pytest.mark.parametrize("suffix, lineno, bad, match", [
    (".bag.csv", 2, "11,1.0,2.0", "expected seq, t and 450 ranges, got 1"),
    (".bag.csv", 3, "12,1.0," + ",".join(["x"] * 450), "not a number"),
    (".bag.wc", 2, "12,[[1.0, 0.5], [2.0]]", "bad annotation list"),
    (".bag.wc", 1, "10 [[1.0, 0.5]]", "expected 'seq,"),
    (".bag.wa", 1, "10,[[1.0, 0.5]", "bad annotation list"),
    (".bag.odom2", 2, "11,1.0,2.0", "expected 5 values"),
])
def test_malformed_lines_name_file_and_line(tmp_path, suffix, lineno, bad, match):
    split = _write(tmp_path, _scans(4), annotate=lambda i: True)
    path = split / f"rec-a{suffix}"
    lines = path.read_text().splitlines()
    lines[lineno - 1] = bad
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DrowFormatError, match=match) as e:
        rec = read_recording(split / "rec-a.bag.csv")
        list(rec.scans())
    assert f"{path}:{lineno}" in str(e.value)


def test_class_files_must_list_same_seqs(tmp_path):
    split = _write(tmp_path, _scans(4))
    wa = split / "rec-a.bag.wa"
    wa.write_text("\n".join(wa.read_text().splitlines()[:-1]) + "\n")
    with pytest.raises(DrowFormatError, match=r"rec-a.bag.wa: lacks seq 12"):
        read_recording(split / "rec-a.bag.csv")


def test_writer_refuses_other_geometry_and_empty_split_errors(tmp_path):
    with DrowRecordingWriter(tmp_path / "x", "r") as w:
        with pytest.raises(ValueError, match="DROW geometry"):
            w.add(Scan(np.ones(450), 0.0, 0.01))
    with pytest.raises(FileNotFoundError, match="no such split folder"):
        read_split(tmp_path / "x" / "nothing-here-but-a-dir")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no .*bag.csv recordings"):
        read_split(tmp_path / "empty")
