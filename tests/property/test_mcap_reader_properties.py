"""Properties of `McapLog` (drow_detect/data/mcap_io.py) on damaged logs the project wrote.

A log written by `McapLogWriter` (small chunks: several per log) is truncated at a random offset
or has random bytes flipped. Whatever the damage, reading raises nothing but `McapReadError`
(a RuntimeError naming the file); the scans delivered before it are exactly the first scans of
the intact log, in order, with seq = their index; every scan of a chunk that lies wholly before
the damage is delivered before the error; and a read that ends without an error delivered every
scan (a damaged byte never silently drops, adds or changes a scan).
"""

from __future__ import annotations

import functools
import logging
import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import event
from hypothesis import strategies as st

from drow_detect.data.ground_truth import GtFrame, GtObject
from drow_detect.data.mcap_io import McapLog, McapLogWriter, McapReadError
from drow_detect.scan import Scan
from tests.property.twice import fast_and_slow

N_SCANS = 12


def _scan(i: int) -> Scan:
    r = np.linspace(1.0, 5.0, 40) + 0.01 * i
    r[3], r[5], r[7] = np.nan, np.inf, 0.0
    return Scan(r, math.radians(135), math.radians(-2.0), 0.05, 29.0,
                stamp=1669045981.25 + i * 0.08, frame_id="front_laser_link", seq=i)


@functools.cache
def intact_log() -> tuple[bytes, list[Scan], list[tuple[int, int, int]]]:
    """(bytes of the log, its scans as read back, (start, end offset, scans so far) per
    chunk)."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.mcap"
        with McapLogWriter(path, chunk_size=1024) as w:
            w.write_tf(_scan(0).stamp, "base_link", "laser", 0.3, 0.0, 0.0, static=True)
            for i in range(N_SCANS):
                s = _scan(i)
                w.write_scan("/scan", s)
                w.write_odometry("/odom", s.stamp, 0.1 * i, 0.0, 0.02 * i)
                if i % 3 == 0:
                    w.write_ground_truth(s.stamp, "laser", GtFrame(
                        i, s.stamp, (GtObject(1, "walker", 1.0 + i, 2.0),)))
        log = McapLog(path)
        scans = list(log.scans("/scan"))
        summary = log._summary
        assert summary is not None and len(summary.chunk_indexes) > 3
        scan_channel = next(c for c in summary.channels.values() if c.topic == "/scan").id
        chunk_ends, total = [], 0
        for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if scan_channel in ci.message_index_offsets:
                total += _scans_in_chunk(path, ci, scan_channel)
            chunk_ends.append((ci.chunk_start_offset,
                               ci.chunk_start_offset + ci.chunk_length, total))
        assert total == N_SCANS
        return path.read_bytes(), scans, chunk_ends


def _scans_in_chunk(path: Path, ci, channel_id: int) -> int:
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    with path.open("rb") as f:
        f.seek(ci.chunk_start_offset + 9)
        chunk = Chunk.read(ReadDataStream(f))
    return sum(1 for r in breakup_chunk(chunk) if isinstance(r, Message)
               and r.channel_id == channel_id)


def _scans_before(offset: int) -> int:
    """Scans in the chunks that end at or before byte `offset` (intact whatever follows)."""
    return max([n for _, end, n in intact_log()[2] if end <= offset], default=0)


def _read(path: Path) -> tuple[list[Scan], McapReadError | None]:
    got: list[Scan] = []
    try:
        log = McapLog(path)
        for s in log.scans("/scan"):
            got.append(s)
    except McapReadError as exc:
        return got, exc
    return got, None


def check_damaged_log(kind: str, data: st.DataObject) -> None:
    original, scans, _ = intact_log()
    if kind == "truncate":
        first = data.draw(st.integers(0, len(original) - 1), label="cut")
        damaged = original[:first]
    else:
        flips = data.draw(st.lists(st.tuples(st.integers(0, len(original) - 1),
                                             st.integers(1, 255)), min_size=1, max_size=3),
                          label="flips")
        b = bytearray(original)
        for i, x in flips:
            b[i] ^= x
        damaged = bytes(b)
        first = min(i for i, _ in flips)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "damaged.mcap"
        path.write_bytes(damaged)
        logging.disable(logging.WARNING)  # "no readable summary" on every damaged file
        try:
            got, err = _read(path)
            other = _other_readers(path)
        finally:
            logging.disable(logging.NOTSET)
    assert [s.seq for s in got] == list(range(len(got)))
    assert len(got) <= N_SCANS and all(a == b for a, b in zip(got, scans))
    if err is None:
        event(f"{kind}: read to the end")
        assert kind != "truncate"
        assert len(got) == N_SCANS
    else:
        event(f"{kind}: McapReadError")
        assert str(err).startswith(f"{path}: ")
        assert re.match(r"(truncated or corrupt after \d+ messages|no summary section|summary "
                        r"section fails its CRC|topic /scan: summary lists|no LaserScan topic "
                        r"'/scan' in the part that could be read|empty file \(0 bytes\)|not an MCAP file)",
                        str(err)[len(str(path)) + 2:]), str(err)
        assert len(got) >= _scans_before(first)
    assert other in ("ok", "McapReadError")


def _other_readers(path: Path) -> str:
    """topics(), odometry() and messages() on the damaged file: only McapReadError."""
    try:
        log = McapLog(path)
        log.topics()
        for pose in log.odometry("/odom"):
            assert math.isfinite(pose.x) and math.isfinite(pose.phi)
        for _ in log.messages():
            pass
    except McapReadError:
        return "McapReadError"
    return "ok"


test_mcap_reader_damaged_log, test_mcap_reader_damaged_log_slow = (
    pytest.mark.parametrize("kind", ["truncate", "flip"])(t)
    for t in fast_and_slow(data=st.data(), fast=60)(check_damaged_log))


def test_intact_log_reads_completely(tmp_path):
    original, scans, _ = intact_log()
    path = tmp_path / "log.mcap"
    path.write_bytes(original)
    got, err = _read(path)
    assert err is None and [s.seq for s in got] == list(range(N_SCANS))
    assert all(a.n_beams == 40 and a.frame_id == "front_laser_link" for a in got)


def test_a_chunk_whose_opcode_is_flipped_is_an_error_not_a_skipped_chunk(tmp_path):
    """Found by the property above: a streaming reader skips a record of unknown opcode, so a
    flipped chunk opcode (0x06 -> 0x86) silently dropped that chunk's scans and renumbered the
    later ones; `McapLog` now reads a log by its (CRC-checked) summary's chunk index."""
    original, scans, chunks = intact_log()
    k = next(i for i in range(1, len(chunks)) if chunks[i - 1][2] >= 2)  # scans before it
    start = chunks[k][0]
    assert original[start] == 0x06  # the opcode of a chunk record
    bad = bytearray(original)
    bad[start] ^= 0x80
    path = tmp_path / "opcode.mcap"
    path.write_bytes(bytes(bad))
    got, err = _read(path)
    assert err is not None and f"{path}: truncated or corrupt after" in str(err)
    assert [s.seq for s in got] == list(range(chunks[k - 1][2]))
    assert all(a == b for a, b in zip(got, scans))


def test_a_flipped_byte_in_the_summary_is_an_error_after_every_scan(tmp_path):
    """Found by the property above: a flipped byte in the summary section (which the MCAP
    library does not CRC-check) raised KeyError from `topics()` or changed a topic's schema; the
    footer's summary CRC is now checked, and such a log is streamed and then refused."""
    original, _, _ = intact_log()
    summary_start = int.from_bytes(original[-8 - 20:-8 - 12], "little")
    bad = bytearray(original)
    bad[summary_start + 20] ^= 0x01
    path = tmp_path / "summary.mcap"
    path.write_bytes(bytes(bad))
    got, err = _read(path)
    assert [s.seq for s in got] == list(range(N_SCANS))
    assert err is not None and str(err) == (
        f"{path}: summary section fails its CRC (the file is corrupt); read {N_SCANS} "
        f"messages before its end")
