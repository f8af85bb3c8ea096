"""Properties of the DROW readers (drow_detect/data/drow_dataset.py) on generated recordings.

A recording (``.bag.csv``, ``.bag.wc/.wa/.wp``, ``.bag.odom2``, ``.bag.gt.jsonl``) is written as
text, then one of its files is damaged: truncated at a random offset, bytes flipped, a line
replaced by random text, or the whole file replaced by random text or bytes. Whatever the damage,
the readers raise nothing but `DrowFormatError` (a ValueError naming ``file:line``, or the file)
and `FileNotFoundError`; scans come in file order with increasing seq, finite stamps and the
DROW geometry, every line before the damage is delivered as written before any error, a
truncated last line is an error at its line, and 29.96 (no return) is never a valid beam.
"""

from __future__ import annotations

import json
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event
from hypothesis import strategies as st

from drow_detect.data.drow_dataset import DrowFormatError, read_recording
from drow_detect.scan import DROW_N_BEAMS, DROW_NO_RETURN
from tests.property.twice import fast_and_slow

SUFFIXES = (".bag.csv", ".bag.wc", ".bag.wa", ".bag.wp", ".bag.odom2", ".bag.gt.jsonl")
CLASS_FILES = {".bag.wc": "wheelchair", ".bag.wa": "walker", ".bag.wp": "person"}


@st.composite
def recordings(draw: st.DrawFn) -> dict:
    """The lines of every file of a well-formed recording, and its scans' values."""
    n = draw(st.integers(1, 5))
    seqs = sorted(draw(st.sets(st.integers(0, 10_000), min_size=n, max_size=n)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    scans = []
    for k, seq in enumerate(seqs):
        r = np.round(rng.uniform(0.02, 29.9, DROW_N_BEAMS), 3)
        r[rng.random(DROW_N_BEAMS) < 0.1] = DROW_NO_RETURN
        scans.append((seq, round(100.0 + k / 13.0, 6), r))
    csv = [f"{seq},{t:.6f}," + ",".join(f"{v:.3f}" for v in r) for seq, t, r in scans]
    annotated = [s for s, _, _ in scans if draw(st.booleans())]
    cls_lines = {}
    for suffix in CLASS_FILES:
        cls_lines[suffix] = [
            f"{s}," + json.dumps([[round(float(rng.uniform(0.5, 20)), 3),
                                   round(float(rng.uniform(-1.9, 1.9)), 3)]
                                  for _ in range(rng.integers(0, 3))]) for s in annotated]
    odom = [f"{seq},{t:.6f},{0.1 * k:.6f},0.000000,{0.01 * k:.6f}"
            for k, (seq, t, _) in enumerate(scans)]
    gt = [json.dumps({"seq": seq, "t": t, "objects": [
        {"id": 1, "class": "walker", "x": 1.0, "y": 2.0, "vx": 0.0, "vy": 0.0}]})
        for seq, t, _ in scans]
    files = {".bag.csv": csv, **cls_lines, ".bag.odom2": odom, ".bag.gt.jsonl": gt}
    return {"files": {k: "".join(line + "\n" for line in v).encode() for k, v in files.items()},
            "scans": scans, "annotated": annotated}


DAMAGES = ("none", "truncate", "flip", "line", "text", "bytes", "missing")


@st.composite
def damaged(draw: st.DrawFn, kind: str) -> tuple[dict, str, str, dict]:
    rec = draw(recordings())
    target = draw(st.sampled_from(SUFFIXES + (".bag.csv",) * 4))  # the scans most often
    data = rec["files"][target]
    if kind == "flip" and not data:  # an empty class file (no annotated scan)
        kind = "none"
    info: dict = {}
    if kind == "truncate":
        cut = draw(st.integers(0, len(data)))
        info["cut"] = cut
        data = data[:cut]
    elif kind == "flip":
        b = bytearray(data)
        flips = draw(st.lists(st.tuples(st.integers(0, len(b) - 1), st.integers(1, 255)),
                              min_size=1, max_size=3))
        for i, x in flips:
            b[i] ^= x
        info["first"] = min(i for i, _ in flips)
        data = bytes(b)
    elif kind == "line":
        lines = data.split(b"\n")[:-1]
        k = draw(st.integers(0, len(lines) - 1)) if lines else 0
        junk = draw(st.text(max_size=60)).replace("\n", " ").encode("utf-8", "surrogatepass")
        info["first"] = sum(len(x) + 1 for x in lines[:k])
        lines[k:k + 1] = [junk]
        data = b"".join(x + b"\n" for x in lines)
    elif kind == "text":
        data = draw(st.text(max_size=300)).encode("utf-8", "surrogatepass")
        info["first"] = 0
    elif kind == "bytes":
        data = draw(st.binary(max_size=300))
        info["first"] = 0
    elif kind == "missing":
        data = None
    files = dict(rec["files"])
    files[target] = data
    return rec, target, kind, {**info, "files": files}


def _line_of(data: bytes, offset: int) -> int:
    """0-based index of the line holding byte `offset`."""
    return data[:offset].count(b"\n")


def check_drow_reader(kind: str, data: st.DataObject) -> None:
    rec, target, kind, info = data.draw(damaged(kind), label="case")
    event(f"damage: {kind} {target}")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for suffix, content in info["files"].items():
            if content is not None:
                (folder / f"r{suffix}").write_bytes(content)
        csv_path = folder / "r.bag.csv"
        try:
            recording = read_recording(csv_path)
        except FileNotFoundError as exc:
            assert target == ".bag.csv" and kind == "missing"
            assert str(csv_path) in str(exc)
            return
        except DrowFormatError as exc:
            assert target != ".bag.csv", "the csv is only read when scans are asked for"
            _names_a_file(str(exc), folder)
            event("read_recording refused")
            return
        if kind == "missing":
            name = "r" + target
            assert target in (".bag.wp", ".bag.odom2", ".bag.gt.jsonl"), target
            assert name in recording.missing or target == ".bag.gt.jsonl"
        got, err = [], None
        try:
            for scan in recording.scans():
                got.append(scan)
        except DrowFormatError as exc:
            err = exc
            _names_a_file(str(exc), folder)
            assert str(exc).startswith(f"{csv_path}:")
        _check_scans(got)
        written = rec["scans"]
        if target != ".bag.csv" or kind in ("none", "missing"):
            assert err is None
            _same(got, written)
        else:
            csv = rec["files"][".bag.csv"]
            if kind == "truncate":
                cut = info["cut"]
                whole = _line_of(csv, cut)  # lines wholly before the cut
                _same(got, written[:whole])
                if cut == 0 or csv[cut - 1:cut] == b"\n":  # at a line's end: fewer scans
                    assert err is None and len(got) == whole
                else:  # a cut inside a line: that line is an error naming it
                    assert err is not None
                    assert re.match(rf"{re.escape(str(csv_path))}:{whole + 1}: ", str(err))
            else:
                intact = _line_of(csv, info["first"])
                _same(got[:intact], written[:intact])
                if err is not None:
                    assert len(got) >= intact
        stamps = []
        try:
            for seq_t in recording.stamps():
                stamps.append(seq_t)
        except DrowFormatError as exc:
            assert str(exc).startswith(f"{csv_path}:")
        common = min(len(stamps), len(got))
        assert stamps[:common] == [(s.seq, s.stamp) for s in got[:common]]
        _check_annotations(recording)
        try:
            frames = list(recording.ground_truth())
        except (DrowFormatError, FileNotFoundError) as exc:
            _names_a_file(str(exc), folder)
        else:
            assert all(math.isfinite(f.t) for f in frames)


def _names_a_file(msg: str, folder: Path) -> None:
    assert re.match(rf"({re.escape(str(folder))}/)?r\.bag\.[a-z2.]+(:\d+)?: ", msg), msg


def _check_scans(got: list) -> None:
    seqs = [s.seq for s in got]
    assert seqs == sorted(set(seqs))
    for s in got:
        assert s.n_beams == DROW_N_BEAMS and math.isfinite(s.stamp)
        assert not np.any(s.valid & (s.ranges == DROW_NO_RETURN))
        assert not np.any(s.valid & ~np.isfinite(s.ranges))


def _same(got: list, written: list) -> None:
    assert [(s.seq, s.stamp) for s in got] == [(seq, t) for seq, t, _ in written[:len(got)]]
    assert len(got) <= len(written)
    for s, (_, _, r) in zip(got, written):
        assert np.array_equal(s.ranges, r)


def _check_annotations(recording) -> None:
    for seq, ann in recording.annotations.items():
        assert ann.seq == seq
        for cls, arr in ann.centres.items():
            assert arr.ndim == 2 and arr.shape[1] == 2
            assert np.all(np.isfinite(arr)) and np.all(arr[:, 0] >= 0)
    if recording.odometry is not None:
        assert recording.odometry.shape[1] == 5 and np.all(np.isfinite(recording.odometry))


test_drow_reader_damaged_files, test_drow_reader_damaged_files_slow = (
    pytest.mark.parametrize("kind", DAMAGES)(t)
    for t in fast_and_slow(data=st.data(), fast=30)(check_drow_reader))


def check_garbage_files(texts: dict[str, bytes]) -> None:
    """Every file random text or bytes: only the documented errors, never a crash."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for suffix, data in texts.items():
            (folder / f"r{suffix}").write_bytes(data)
        try:
            recording = read_recording(folder / "r.bag.csv")
            _check_annotations(recording)
            got = []
            for scan in recording.scans():
                got.append(scan)
            _check_scans(got)
        except DrowFormatError as exc:
            _names_a_file(str(exc), folder)
        try:
            list(read_recording(folder / "r.bag.csv").stamps())
        except DrowFormatError:
            pass


garbage = st.one_of(
    st.binary(max_size=200),
    st.text(max_size=200).map(lambda t: t.encode("utf-8", "surrogatepass")),
    st.lists(st.text(st.sampled_from("0123456789.,-e[] nainf\t"), max_size=40),
             max_size=6).map(lambda ls: "".join(x + "\n" for x in ls).encode()),
    st.lists(st.integers(0, 10**6).map(lambda s: f"{s},["), max_size=3).map(
        lambda ls: "\n".join(ls).encode() + b"[" * 5000 + b"\n"),
)
test_drow_reader_garbage, test_drow_reader_garbage_slow = fast_and_slow(
    st.fixed_dictionaries({s: garbage for s in SUFFIXES}), fast=60,
)(check_garbage_files)


@pytest.mark.parametrize("value", ["1" + "0" * 400, "1e400", "[" * 5000])
def test_annotation_values_beyond_float_or_nesting_are_format_errors(tmp_path, value):
    """Found by the properties above: an annotation of a huge integer raised OverflowError and a
    deeply nested list RecursionError; both are now a DrowFormatError at the line."""
    (tmp_path / "r.bag.csv").write_text("")
    (tmp_path / "r.bag.wc").write_text(f"0,[[{value},0.5]]\n")
    (tmp_path / "r.bag.wa").write_text("0,[]\n")
    with pytest.raises(DrowFormatError, match=re.escape(f"{tmp_path}/r.bag.wc:1: ")):
        read_recording(tmp_path / "r.bag.csv")
