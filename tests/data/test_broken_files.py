"""A corpus of broken files, generated in tmp_path (issue 12): a DROW recording, a detections
JSON Lines file and an MCAP log, each truncated at several offsets, with flipped bytes, empty,
binary garbage and under the wrong extension. Each case pins the reader's exact message (file,
and line where the reader gives one) and what it delivered before the error.
"""

from __future__ import annotations

import logging
import math
import re

import numpy as np
import pytest

from drow_detect.data.drow_dataset import DrowFormatError, DrowRecordingWriter, read_recording
from drow_detect.data.ground_truth import Annotations, GtObject
from drow_detect.data.mcap_io import MCAP_MAGIC, McapLog, McapLogWriter, McapReadError
from drow_detect.scan import DROW_N_BEAMS, Scan
from drow_detect.detections_io import DetectionsFormatError
from drow_track.io_jsonl import write_jsonl
from drow_track.types import Detection
from fusion.track_cli import iter_detections
from tests.track_input import detection_record

PNG = b"\x89PNG\r\n\x1a\n" + bytes(range(100))
"""Binary garbage: a PNG signature (0x89 is no UTF-8 start byte) and some bytes."""


def _flip(data: bytes, at: int, value: int | None = None, xor: int = 0) -> bytes:
    b = bytearray(data)
    b[at] = value if value is not None else b[at] ^ xor
    return bytes(b)


def _exact(text: str) -> str:
    """A `match` pattern for exactly this message."""
    return "^" + re.escape(text) + "$"


# -- a DROW recording -----------------------------------------------------------------------

def _drow(tmp_path):
    """Three scans (seq 10, 11, 12; 11 not annotated) with odometry; returns the csv path."""
    with DrowRecordingWriter(tmp_path, "rec") as w:
        for i in range(3):
            r = np.round(np.linspace(1.0, 20.0, DROW_N_BEAMS) + 0.001 * i, 3)
            r[5] = np.nan
            ann = (Annotations.from_objects(10 + i, [GtObject(1, "walker", 2.0, 1.0)])
                   if i != 1 else None)
            w.add(Scan.drow(r, stamp=100.0 + i / 13, seq=10 + i), odom=(0.1 * i, 0.0, 0.0),
                  annotations=ann)
    return tmp_path / "rec.bag.csv"


def _scan_seqs(csv, error=DrowFormatError, match=None):
    """The seqs delivered by `scans()` and, with `match`, the error after them."""
    got = []
    rec = read_recording(csv)
    if match is None:
        got.extend(s.seq for s in rec.scans())
        return got
    with pytest.raises(error, match=match):
        for s in rec.scans():
            got.append(s.seq)
    return got


DROW_LINE = 2952
"""Bytes of each line of `_drow`'s csv, its newline included."""


@pytest.mark.parametrize("cut, line, seqs", [
    (7, 1, []),                     # inside the first line
    (DROW_LINE + 5, 2, [10]),       # five bytes into the second line
    (3 * DROW_LINE - 1, 3, [10, 11]),  # only the last newline lost (2.068 cut to 2. parses)
])
def test_drow_csv_truncated_inside_a_line(tmp_path, cut, line, seqs):
    csv = _drow(tmp_path)
    data = csv.read_bytes()
    assert len(data) == 3 * DROW_LINE and data.index(b"\n") == DROW_LINE - 1
    csv.write_bytes(data[:cut])
    assert _scan_seqs(csv, match=_exact(
        f"{csv}:{line}: the last line ends without a newline: the file is truncated")) == seqs


@pytest.mark.parametrize("cut, seqs", [(0, []), (DROW_LINE, [10]), (2 * DROW_LINE, [10, 11])])
def test_drow_csv_truncated_at_a_line_end_is_a_shorter_recording(tmp_path, cut, seqs):
    csv = _drow(tmp_path)
    csv.write_bytes(csv.read_bytes()[:cut])
    assert _scan_seqs(csv) == seqs


def test_drow_csv_flipped_bytes(tmp_path):
    csv = _drow(tmp_path)
    data = csv.read_bytes()
    line2 = DROW_LINE
    cases = [
        (_flip(data, line2 + 20, 0xFF), "not UTF-8 text (a binary or corrupt file)"),
        (_flip(data, data.index(b",", line2 + 30), ord(";")),
         "expected seq, t and 450 ranges, got 449 ranges"),
        (_flip(data, line2 + 30, ord("x")),
         "not a number: could not convert string to float: '1.08x'"),
        (_flip(data, line2, ord("0")), "seq 1 does not increase (previous 10)"),  # 11 -> 01
    ]
    for broken, msg in cases:
        csv.write_bytes(broken)
        assert _scan_seqs(csv, match=_exact(f"{csv}:2: {msg}")) == [10]


def test_drow_csv_flipped_digit_is_undetectable(tmp_path):
    """A flipped digit in a range is still a number: no format can tell (what MCAP's CRCs are
    for). The scan is delivered with the changed reading."""
    csv = _drow(tmp_path)
    data = csv.read_bytes()
    at = DROW_LINE + 30
    assert data[at - 4:at + 1] == b"1.086"
    csv.write_bytes(_flip(data, at, ord("7")))
    scans = list(read_recording(csv).scans())
    assert [s.seq for s in scans] == [10, 11, 12] and scans[1].ranges[2] == 1.087


def test_drow_csv_empty_is_a_recording_without_scans(tmp_path):
    csv = _drow(tmp_path)
    csv.write_bytes(b"")
    assert _scan_seqs(csv) == []
    assert list(read_recording(csv).stamps()) == []


@pytest.mark.parametrize("garbage, msg", [
    (PNG, "not UTF-8 text (a binary or corrupt file)"),
    (bytes(64), "the last line ends without a newline: the file is truncated"),
    (bytes(64) + b"\n", "expected seq, t and 450 ranges, got 0 ranges"),
    (b'{"seq": 10, "stamp": 0.0, "detections": []}\n',  # a detections file
     "expected seq, t and 450 ranges, got 1 ranges"),
])
def test_drow_csv_binary_garbage(tmp_path, garbage, msg):
    csv = _drow(tmp_path)
    csv.write_bytes(garbage)
    assert _scan_seqs(csv, match=_exact(f"{csv}:1: {msg}")) == []


@pytest.mark.parametrize("name", ["rec.csv", "rec.bag.txt", "rec.mcap", "rec.bag"])
def test_drow_wrong_extension(tmp_path, name):
    csv = _drow(tmp_path)
    wrong = csv.rename(tmp_path / name)
    with pytest.raises(DrowFormatError, match=_exact(
            f"{wrong}: a DROW recording is named <stem>.bag.csv")):
        read_recording(wrong)


def test_drow_missing_csv(tmp_path):
    csv = _drow(tmp_path)
    csv.unlink()
    with pytest.raises(FileNotFoundError, match=_exact(f"{csv}: no such recording")):
        read_recording(csv)


def test_drow_class_and_odometry_files_broken(tmp_path):
    csv = _drow(tmp_path)
    wc, wa, odom = (tmp_path / f"rec.bag{s}" for s in (".wc", ".wa", ".odom2"))
    good = {p: p.read_bytes() for p in (wc, wa, odom)}
    assert good[wc] == b"10,[]\n12,[]\n"
    cases = [
        (wc, good[wc][:-3], f"{wc}:2: the last line ends without a newline: the file is "
                            f"truncated"),
        (wc, _flip(good[wc], 7, 0xC0), f"{wc}:2: not UTF-8 text (a binary or corrupt file)"),
        (wc, b"", f"{wc.name}: lacks seq 10 that other class files annotate (the class files "
                  f"must list the same seqs)"),
        (wc, PNG, f"{wc}:1: not UTF-8 text (a binary or corrupt file)"),
        (wc, b"10,[[1" + b"0" * 400 + b", 0.5]]\n12,[]\n",
         f"{wc}:1: bad annotation list: int too large to convert to float"),
        (wa, good[wa].split(b"\n")[0] + b"\n", f"{wa.name}: lacks seq 12 that other class "
                                               f"files annotate (the class files must list "
                                               f"the same seqs)"),
        (odom, good[odom][:-4], f"{odom}:3: the last line ends without a newline: the file is "
                                f"truncated"),
        (odom, _flip(good[odom], 45, 0xFE), f"{odom}:2: not UTF-8 text (a binary or corrupt "
                                            f"file)"),
        (odom, _flip(good[odom], good[odom].index(b",", 45), ord(";")),
         f"{odom}:2: expected 5 values (seq,t,x,y,phi), got 4"),
    ]
    for path, broken, msg in cases:
        path.write_bytes(broken)
        with pytest.raises(DrowFormatError, match=_exact(msg)):
            read_recording(csv)
        path.write_bytes(good[path])
    wc.unlink()
    with pytest.raises(DrowFormatError, match=_exact(
            f"{wc}: missing; a DROW recording needs its .wc annotations (only .wp and .odom2 "
            f"may be missing)")):
        read_recording(csv)


# -- a detections JSON Lines file ----------------------------------------------------------

CLASSES = ("wheelchair", "walker", "person")
LINE = 140
"""Length of each line the writer writes below (without its newline)."""


def _jsonl(tmp_path, name="det.jsonl"):
    path = tmp_path / name
    with path.open("w") as f:
        for k in range(3):
            write_jsonl(f, detection_record(k, 0.5 * k, [Detection(
                1.0 + k, -2.0, 0.5, {"walker": 0.75, "person": 0.25})]))
    data = path.read_bytes()
    assert data.index(b"\n") == LINE and data[:9] == b'{"seq":0,'
    return path, data


def _record_seqs(path, match=None):
    got = []
    if match is None:
        got.extend(r.seq for r in iter_detections(path, CLASSES))
        return got
    with pytest.raises(DetectionsFormatError, match=match):
        for r in iter_detections(path, CLASSES):
            got.append(r.seq)
    return got


@pytest.mark.parametrize("cut, line, msg, seqs", [
    (LINE + 1 + 5, 2, "not valid JSON: Unterminated string starting at (column 2)", [0]),
    (LINE + 1 + 20, 2, "not valid JSON: Expecting ',' delimiter (column 21)", [0]),
    (3 * (LINE + 1) - 2, 3, "not valid JSON: Expecting ',' delimiter (column 140)", [0, 1]),
])
def test_jsonl_truncated_inside_a_line(tmp_path, cut, line, msg, seqs):
    path, data = _jsonl(tmp_path)
    path.write_bytes(data[:cut])
    assert _record_seqs(path, match=_exact(f"{path}:{line}: {msg}")) == seqs


@pytest.mark.parametrize("cut, seqs", [
    (0, []), (LINE + 1, [0]), (2 * (LINE + 1), [0, 1]),
    (3 * (LINE + 1) - 1, [0, 1, 2]),  # only the last newline lost: the line is whole JSON
])
def test_jsonl_truncated_at_a_line_end(tmp_path, cut, seqs):
    path, data = _jsonl(tmp_path)
    path.write_bytes(data[:cut])
    assert _record_seqs(path) == seqs


def test_jsonl_flipped_bytes(tmp_path):
    path, data = _jsonl(tmp_path)
    line2 = LINE + 1
    score = data.index(b'"score":0.5', line2) + len('"score":')
    x = data.index(b'"x":2.0', line2) + len('"x":')
    cases = [
        (_flip(data, line2 + 10, 0xFF), "not UTF-8 text (a binary or corrupt file)"),
        (_flip(data, score, xor=0x05), "detections[0].score must be in [0, 1], got 5.5"),
        (_flip(data, x, ord("N")), "not valid JSON: Expecting value (column 59)"),
        (_flip(data, x, ord("-")), "not valid JSON: Expecting value (column 59)"),
        (_flip(data, line2 + 2, ord("t")), "missing key 'seq'"),  # "seq" -> "teq"
    ]
    for broken, msg in cases:
        path.write_bytes(broken)
        assert _record_seqs(path, match=_exact(f"{path}:2: {msg}")) == [0]


def test_jsonl_empty_or_blank_is_no_scans(tmp_path):
    path = tmp_path / "det.jsonl"
    for text in (b"", b"\n \n\t\n"):
        path.write_bytes(text)
        assert _record_seqs(path) == []


@pytest.mark.parametrize("garbage, msg", [
    (PNG, "not UTF-8 text (a binary or corrupt file)"),
    (bytes(64), "not valid JSON: Expecting value (column 1)"),
    (b"[1, 2]\n", "line must be a JSON object"),
    (b"[" * 5000 + b"\n", "not valid JSON: nested too deeply"),
])
def test_jsonl_binary_garbage(tmp_path, garbage, msg):
    path = tmp_path / "det.jsonl"
    path.write_bytes(garbage)
    assert _record_seqs(path, match=_exact(f"{path}:1: {msg}")) == []


def test_jsonl_wrong_files(tmp_path):
    """The reader goes by content, not by name: a detections file under another name reads, a
    DROW csv or an MCAP log given as detections is an error at its first line."""
    path, _ = _jsonl(tmp_path, "det.csv")
    assert _record_seqs(path) == [0, 1, 2]
    csv = _drow(tmp_path / "drow")
    assert _record_seqs(csv, match=_exact(
        f"{csv}:1: not valid JSON: Extra data (column 3)")) == []
    log = tmp_path / "log.mcap"
    _mcap(log)
    assert _record_seqs(log, match=_exact(
        f"{log}:1: not UTF-8 text (a binary or corrupt file)")) == []
    with pytest.raises(FileNotFoundError):
        _record_seqs(tmp_path / "missing.jsonl")


# -- an MCAP log ----------------------------------------------------------------------------

N_SCANS = 12


def _mcap(path):
    """A log the project writes: static TF, then per scan /scan and /odom (small chunks)."""
    with McapLogWriter(path, chunk_size=1024) as w:
        w.write_tf(0.0, "base_link", "laser", 0.3, 0.0, 0.0, static=True)
        for i in range(N_SCANS):
            r = np.linspace(1.0, 5.0, 40) + 0.01 * i
            r[3] = np.nan
            s = Scan(r, math.radians(135), math.radians(-2.0), 0.05, 29.0,
                     stamp=1669045981.25 + i * 0.08, frame_id="laser", seq=i)
            w.write_scan("/scan", s)
            w.write_odometry("/odom", s.stamp, 0.1 * i, 0.0, 0.02 * i)
    return path.read_bytes()


def _chunks(path):
    """(start, end, scans in the chunks up to this one) of every chunk, from the summary."""
    from mcap.data_stream import ReadDataStream
    from mcap.reader import SeekingReader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    out, total = [], 0
    with path.open("rb") as f:
        summary = SeekingReader(f).get_summary()
        scan_id = next(c.id for c in summary.channels.values() if c.topic == "/scan")
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(ci.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            total += sum(1 for r in breakup_chunk(chunk)
                         if isinstance(r, Message) and r.channel_id == scan_id)
            out.append((ci.chunk_start_offset, ci.chunk_start_offset + ci.chunk_length, total))
    assert total == N_SCANS and len(out) > 4
    return out


@pytest.fixture
def mcap_log(tmp_path):
    path = tmp_path / "log.mcap"
    data = _mcap(path)
    return path, data, _chunks(path)


def _scans_then(path, match):
    got = []
    with pytest.raises(McapReadError, match=match):
        for s in McapLog(path).scans("/scan"):
            got.append(s.seq)
    return got


@pytest.fixture(autouse=True)
def _quiet(caplog):
    caplog.set_level(logging.ERROR, logger="drow_detect.data.mcap_io")


def _truncated(path, n, size, what="EndOfFile: unexpected end of file", at=None):
    return _exact(f"{path}: truncated or corrupt after {n} messages (at byte "
                  f"{size if at is None else at} of {size}): {what}")


def test_mcap_truncated_at_several_offsets(mcap_log):
    path, data, chunks = mcap_log
    cut_path = path.with_name("cut.mcap")
    start, end, _ = chunks[4]
    scans_before = chunks[3][2]
    cases = [
        (4, [], "error: unpack requires a buffer of 8 bytes"),  # inside the magic
        (start + 40, list(range(scans_before)), "error: unpack requires a buffer of 4 bytes"),
        (end, list(range(chunks[4][2])), "EndOfFile: unexpected end of file"),  # a chunk's end
        (len(data) - 37, list(range(N_SCANS)), "EndOfFile: unexpected end of file"),  # footer
        (len(data) - 8, list(range(N_SCANS)), "EndOfFile: unexpected end of file"),  # magic
    ]
    for cut, seqs, what in cases:
        cut_path.write_bytes(data[:cut])
        assert _scans_then(cut_path, _truncated(cut_path, len(seqs), cut, what)) == seqs
    for cut in range(len(data) // 3, len(data) // 2, 97):  # wherever a cut falls: the scans
        cut_path.write_bytes(data[:cut])                    # of the chunks wholly before it
        n = max((k for _, e, k in chunks if e <= cut), default=0)
        assert _scans_then(cut_path, "^" + re.escape(
            f"{cut_path}: truncated or corrupt after {n} messages (at byte {cut} of {cut}): "
        )) == list(range(n))


def test_mcap_flipped_bytes(mcap_log):
    path, data, chunks = mcap_log
    bad = path.with_name("flip.mcap")
    start, end, n = chunks[4]
    before = chunks[3][2]
    summary_start = int.from_bytes(data[-28:-20], "little")
    # a byte of a chunk's compressed data: its CRC fails, the chunks before it were delivered
    bad.write_bytes(_flip(data, start + 100, xor=0x01))
    assert _scans_then(bad, "^" + re.escape(
        f"{bad}: truncated or corrupt after {before} messages (at byte {end} of {len(data)}): "
        f"CRCValidationError: crc validation failed in Chunk, expected: ")) == list(range(before))
    # a chunk's opcode (an unknown record to a streaming reader): read by the index, not skipped
    bad.write_bytes(_flip(data, start, xor=0x80))
    assert _scans_then(bad, "^" + re.escape(
        f"{bad}: truncated or corrupt after {before} messages (at byte {start + 1} of "
        f"{len(data)}): McapError: no chunk record at byte {start}")) == list(range(before))
    # the summary: its CRC fails, the log is streamed, then refused
    bad.write_bytes(_flip(data, summary_start + 20, xor=0x01))
    assert _scans_then(bad, _exact(
        f"{bad}: summary section fails its CRC (the file is corrupt); read {N_SCANS} messages "
        f"before its end")) == list(range(N_SCANS))
    # the leading magic: refused when the log is opened
    bad.write_bytes(_flip(data, 0, xor=0x01))
    with pytest.raises(McapReadError, match=_not_mcap(bad, b"\x88MCAP0\r\n")):
        McapLog(bad)


def _not_mcap(path, head):
    return _exact(f"{path}: not an MCAP file (it starts with {head!r}, not the MCAP magic "
                  f"{MCAP_MAGIC!r})")


def test_mcap_empty(tmp_path):
    path = tmp_path / "empty.mcap"
    path.write_bytes(b"")
    assert _scans_then(path, _exact(f"{path}: empty file (0 bytes), not an MCAP log")) == []


@pytest.mark.parametrize("garbage, head", [
    (PNG, b"\x89PNG\r\n\x1a\n"),  # its first byte is the magic's: the rest is not
    (bytes(range(256)) * 4, bytes(range(8))),
])
def test_mcap_binary_garbage(tmp_path, garbage, head):
    path = tmp_path / "garbage.mcap"
    path.write_bytes(garbage)
    with pytest.raises(McapReadError, match=_not_mcap(path, head)):
        McapLog(path)  # refused when opened, before any read


def test_mcap_cut_inside_a_chunk_names_the_cut_not_a_footer_read_from_chunk_bytes(
        mcap_log, caplog):
    path, data, chunks = mcap_log
    start, end, _ = chunks[4]
    cut = path.with_name("cut_chunk.mcap")
    cut.write_bytes(data[:start + (end - start) // 2])
    with caplog.at_level(logging.WARNING, logger="drow_detect.data.mcap_io"):
        McapLog(cut)
    assert "does not end with the MCAP magic: truncated" in caplog.text
    assert "record has length" not in caplog.text and "no readable summary" not in caplog.text


def test_mcap_wrong_files(tmp_path):
    """`McapLog` goes by content: a log under another name reads whole; a DROW csv or a
    detections file given as a log is refused at its magic."""
    log = tmp_path / "log.bag"
    _mcap(log)
    assert [s.seq for s in McapLog(log).scans("/scan")] == list(range(N_SCANS))
    csv = _drow(tmp_path / "drow")
    assert _scans_then(csv, _not_mcap(csv, csv.read_bytes()[:8])) == []
    det, _ = _jsonl(tmp_path)
    assert _scans_then(det, _not_mcap(det, det.read_bytes()[:8])) == []
    assert det.read_bytes()[:2] == b'{"' and csv.read_bytes()[:1].isdigit()
    with pytest.raises(FileNotFoundError, match=_exact(
            f"{tmp_path / 'missing.mcap'}: no such MCAP file")):
        McapLog(tmp_path / "missing.mcap")


def test_mcap_truncated_before_any_scan_chunk(mcap_log):
    """The first chunk holds only /tf_static: cut after it, the log has no /scan in what could
    be read, which is a McapReadError naming the file (was: a ValueError saying the log has no
    such topic)."""
    path, data, chunks = mcap_log
    assert chunks[0][2] == 0
    cut = path.with_name("cut.mcap")
    cut.write_bytes(data[:chunks[0][1]])
    assert _scans_then(cut, _exact(
        f"{cut}: no LaserScan topic '/scan' in the part that could be read (no readable summary "
        f"section: the file is truncated or corrupt); LaserScan topics there: none")) == []
    with pytest.raises(McapReadError, match=_exact(
            f"{cut}: no LaserScan topic in the part that could be read (no readable summary "
            f"section: the file is truncated or corrupt); LaserScan topics there: none")):
        next(McapLog(cut).scans())
