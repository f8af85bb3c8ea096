"""Read and write the public DROW dataset layout (and the simulator's ground truth beside it).

A split folder holds recordings ``<stem>.bag.csv`` (``seq,t,r_0..r_449``) with ``.bag.wc``,
``.bag.wa``, ``.bag.wp`` (``seq,[[r,phi],...]`` on annotated scans only) and ``.bag.odom2``
(``seq,t,x,y,phi``). The simulator adds ``.bag.gt.jsonl`` (full ground truth with identities).
Malformed lines raise `DrowFormatError` naming the file and line (also a binary file, and a last
line without its newline: a truncated file); a missing ``.wp`` or ``.odom2`` is allowed (older
releases lack them) and reported in `Recording.missing`; a missing ``.wc`` or ``.wa`` is an error
(dropping a class would change the metrics).
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Iterator

import numpy as np

from drow_detect.data.text_lines import text_lines
from drow_detect.data.ground_truth import CLASS_FILE_SUFFIX, CLASSES, Annotations, GtFrame
from drow_detect.scan import DROW_N_BEAMS, DROW_NO_RETURN, Scan

log = logging.getLogger(__name__)

CSV_SUFFIX = ".bag.csv"
ODOM_SUFFIX = ".odom2"
GT_SUFFIX = ".gt.jsonl"
OPTIONAL_CLASS_FILES = ("person",)
"""Classes whose annotation file may be missing: older DROW releases have no ``.wp``."""


class DrowFormatError(ValueError):
    """A DROW-format file is malformed; the message names the file and line."""


def _where(path: Path, lineno: int) -> str:
    return f"{path}:{lineno}"


def _parse_scan_head(line: str, path: Path, lineno: int) -> tuple[int, float, str]:
    """(seq, t, the ranges' text) of a scan line, checked: seq, t and `DROW_N_BEAMS` ranges, seq
    an integer, t a finite number (the ranges themselves are converted by the caller)."""
    n_ranges = line.count(",") - 1
    if n_ranges != DROW_N_BEAMS:
        raise DrowFormatError(f"{_where(path, lineno)}: expected seq, t and {DROW_N_BEAMS} "
                              f"ranges, got {max(n_ranges, 0)} ranges")
    seq_s, t_s, rest = line.split(",", 2)
    try:
        seq = int(seq_s)
        t = float(t_s)
    except ValueError as exc:
        raise DrowFormatError(f"{_where(path, lineno)}: not a number: {exc}") from None
    if not math.isfinite(t):
        raise DrowFormatError(f"{_where(path, lineno)}: timestamp is {t}")
    return seq, t, rest


_NOT_IN_A_NUMBER = str.maketrans("", "", "0123456789.,+-eEnNaAiIfFtTyY \t")
"""Deletes every character a range list may hold (digits, signs, exponents, nan, inf)."""


def _parse_annotation_line(line: str, path: Path, lineno: int) -> tuple[int, np.ndarray]:
    head, sep, rest = line.partition(",")
    if not sep:
        raise DrowFormatError(f"{_where(path, lineno)}: expected 'seq,[[r,phi],...]'")
    try:
        seq = int(head)
    except ValueError:
        raise DrowFormatError(f"{_where(path, lineno)}: expected 'seq,[[r,phi],...]', "
                              f"seq '{head[:20]}' is not an integer") from None
    try:
        centres = json.loads(rest)
        arr = np.array(centres, dtype=np.float64).reshape(-1, 2) if centres else np.zeros((0, 2))
    except (ValueError, TypeError, OverflowError) as exc:
        raise DrowFormatError(f"{_where(path, lineno)}: bad annotation list: {exc}") from None
    except RecursionError:
        raise DrowFormatError(f"{_where(path, lineno)}: bad annotation list: nested too "
                              f"deeply") from None
    if not isinstance(centres, list) or (centres and arr.shape[0] != len(centres)):
        raise DrowFormatError(f"{_where(path, lineno)}: annotations must be a list of [r, phi]")
    if not np.all(np.isfinite(arr)) or np.any(arr[:, 0] < 0):
        raise DrowFormatError(f"{_where(path, lineno)}: annotation with negative or non-finite r")
    return seq, arr


def _lines(path: Path) -> Iterator[tuple[int, str]]:
    """(line number, stripped text) of every non-blank line. Text that is not UTF-8 (a binary
    file) and a last line without its newline (a truncated file: ``2.068`` cut to ``2.`` would
    still parse) are errors naming the file and line; the lines before them are yielded first."""
    for lineno, line in text_lines(path, DrowFormatError):
        if not line.endswith("\n"):
            if line.strip():
                raise DrowFormatError(f"{_where(path, lineno)}: the last line ends without "
                                      f"a newline: the file is truncated")
            return
        line = line.strip()
        if line:
            yield lineno, line


def read_annotation_file(path: Path) -> dict[int, np.ndarray]:
    """seq -> (k, 2) centres (r, phi) of one class file."""
    out: dict[int, np.ndarray] = {}
    for lineno, line in _lines(path):
        seq, arr = _parse_annotation_line(line, path, lineno)
        if seq in out:
            raise DrowFormatError(f"{_where(path, lineno)}: seq {seq} annotated twice")
        out[seq] = arr
    return out


def read_odometry_file(path: Path) -> np.ndarray:
    """(n, 5) array of seq, t, x, y, phi."""
    rows = []
    for lineno, line in _lines(path):
        parts = line.split(",")
        try:
            if len(parts) != 5:
                raise ValueError(f"expected 5 values (seq,t,x,y,phi), got {len(parts)}")
            row = [float(p) for p in parts]
        except ValueError as exc:
            raise DrowFormatError(f"{_where(path, lineno)}: {exc}") from None
        if not all(math.isfinite(v) for v in row):
            raise DrowFormatError(f"{_where(path, lineno)}: non-finite odometry value")
        rows.append(row)
    return np.array(rows, dtype=np.float64).reshape(-1, 5)


@dataclass
class Recording:
    """One DROW recording: its files, annotations and odometry; scans are streamed."""

    csv_path: Path
    annotations: dict[int, Annotations]
    odometry: np.ndarray | None
    missing: list[str] = field(default_factory=list)

    @property
    def stem(self) -> str:
        return self.csv_path.name[: -len(CSV_SUFFIX)]

    @property
    def gt_path(self) -> Path:
        return self.csv_path.with_name(self.csv_path.name[: -len(".csv")] + GT_SUFFIX)

    def _scan_heads(self) -> Iterator[tuple[int, int, float, str]]:
        """(line number, seq, t, ranges' text) of every scan line; seq must increase."""
        last_seq = None
        for lineno, line in _lines(self.csv_path):
            seq, t, rest = _parse_scan_head(line, self.csv_path, lineno)
            if last_seq is not None and seq <= last_seq:
                raise DrowFormatError(f"{_where(self.csv_path, lineno)}: seq {seq} does not "
                                      f"increase (previous {last_seq})")
            last_seq = seq
            yield lineno, seq, t, rest

    def scans(self) -> Iterator[Scan]:
        """Every scan of the recording in file order (DROW geometry; 29.96 reads as no return)."""
        for lineno, seq, t, rest in self._scan_heads():
            try:
                ranges = np.array(rest.split(","), dtype=np.float64)
            except ValueError as exc:
                raise DrowFormatError(f"{_where(self.csv_path, lineno)}: not a number: {exc}") from None
            yield Scan.drow(ranges, stamp=t, seq=seq, frame_id="laser")

    def stamps(self) -> Iterator[tuple[int, float]]:
        """(seq, t) of every scan, each line checked as `scans` checks it, except that the ranges
        are only checked for characters no number has (converting them costs as much as reading
        the scans; any other unparsable range is reported when the scans are read)."""
        for lineno, seq, t, rest in self._scan_heads():
            junk = rest.translate(_NOT_IN_A_NUMBER)
            if junk:
                raise DrowFormatError(f"{_where(self.csv_path, lineno)}: not a number: a range "
                                      f"contains {junk[:1]!r}")
            yield seq, t

    def annotated_scans(self) -> Iterator[tuple[Scan, Annotations]]:
        """(scan, annotations) for the annotated scans only."""
        for scan in self.scans():
            ann = self.annotations.get(scan.seq)  # type: ignore[arg-type]
            if ann is not None:
                yield scan, ann

    def ground_truth(self) -> Iterator[GtFrame]:
        """The simulator's full per-scan ground truth (`<stem>.bag.gt.jsonl`)."""
        if not self.gt_path.is_file():
            raise FileNotFoundError(f"{self.gt_path}: no full ground truth beside this recording")
        for lineno, line in _lines(self.gt_path):
            try:
                frame = GtFrame.from_json(json.loads(line))
            except (ValueError, KeyError, TypeError, OverflowError) as exc:
                raise DrowFormatError(f"{_where(self.gt_path, lineno)}: {exc}") from None
            except RecursionError:
                raise DrowFormatError(f"{_where(self.gt_path, lineno)}: nested too "
                                      f"deeply") from None
            yield frame


def read_recording(csv_path: str | Path) -> Recording:
    """Open one recording from its `<stem>.bag.csv` path, loading annotations and odometry."""
    csv_path = Path(csv_path)
    if not csv_path.name.endswith(CSV_SUFFIX):
        raise DrowFormatError(f"{csv_path}: a DROW recording is named <stem>{CSV_SUFFIX}")
    if not csv_path.is_file():
        raise FileNotFoundError(f"{csv_path}: no such recording")
    base = csv_path.with_name(csv_path.name[: -len(".csv")])  # <stem>.bag
    per_class: dict[str, dict[int, np.ndarray]] = {}
    missing = []
    for cls in CLASSES:
        path = base.with_name(base.name + CLASS_FILE_SUFFIX[cls])
        if path.is_file():
            per_class[cls] = read_annotation_file(path)
        elif cls in OPTIONAL_CLASS_FILES:
            missing.append(path.name)
        else:
            raise DrowFormatError(f"{path}: missing; a DROW recording needs its "
                                  f"{CLASS_FILE_SUFFIX[cls]} annotations (only "
                                  f"{', '.join(CLASS_FILE_SUFFIX[c] for c in OPTIONAL_CLASS_FILES)}"
                                  f" and {ODOM_SUFFIX} may be missing)")
    seqs = set().union(*per_class.values()) if per_class else set()
    for cls, by_seq in per_class.items():
        lacking = seqs - by_seq.keys()
        if lacking:
            raise DrowFormatError(
                f"{base.name}{CLASS_FILE_SUFFIX[cls]}: lacks seq {min(lacking)} that other "
                f"class files annotate (the class files must list the same seqs)")
    annotations = {s: Annotations(s, {c: per_class[c][s] for c in per_class}) for s in seqs}
    odom_path = base.with_name(base.name + ODOM_SUFFIX)
    odometry = read_odometry_file(odom_path) if odom_path.is_file() else None
    if odometry is None:
        missing.append(odom_path.name)
    if missing:
        log.info("%s: missing %s", csv_path, ", ".join(missing))
    return Recording(csv_path, annotations, odometry, missing)


def read_split(split_dir: str | Path) -> list[Recording]:
    """Every recording of a split folder (e.g. `DROW-data/test/`), sorted by name."""
    split_dir = Path(split_dir)
    if not split_dir.is_dir():
        raise FileNotFoundError(f"{split_dir}: no such split folder")
    paths = sorted(split_dir.glob("*" + CSV_SUFFIX))
    if not paths:
        raise FileNotFoundError(f"{split_dir}: no *{CSV_SUFFIX} recordings in this folder")
    return [read_recording(p) for p in paths]


def _fmt(v: float, decimals: int) -> str:
    return f"{v:.{decimals}f}"


class DrowRecordingWriter:
    """Stream one recording to a split folder in exactly the public DROW layout.

    Ranges are written with `range_decimals` decimals (mm by default, the S300's resolution);
    no-return readings are written as 29.96.
    """

    def __init__(self, split_dir: str | Path, stem: str, classes: tuple[str, ...] = CLASSES,
                 range_decimals: int = 3, write_odometry: bool = True) -> None:
        self.split_dir = Path(split_dir)
        self.split_dir.mkdir(parents=True, exist_ok=True)
        self.stem = stem
        self.classes = classes
        self.range_decimals = range_decimals
        base = self.split_dir / f"{stem}.bag"
        self.csv_path = self.split_dir / f"{stem}{CSV_SUFFIX}"
        self._csv = self.csv_path.open("w")
        self._cls: dict[str, IO[str]] = {
            c: base.with_name(base.name + CLASS_FILE_SUFFIX[c]).open("w") for c in classes}
        self._odom = base.with_name(base.name + ODOM_SUFFIX).open("w") if write_odometry else None
        self._gt: IO[str] | None = None
        self._last_seq: int | None = None
        self.n_scans = 0

    def __enter__(self) -> "DrowRecordingWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add(self, scan: Scan, odom: tuple[float, float, float] | None = None,
            annotations: Annotations | None = None, gt: GtFrame | None = None) -> None:
        """Append one scan, its odometry pose (x, y, phi), annotations and full ground truth."""
        ref = Scan.drow(np.zeros(DROW_N_BEAMS))
        if not scan.same_geometry(ref):
            raise ValueError(f"{self.csv_path}: scan {scan.seq} is not in the DROW geometry "
                             f"({DROW_N_BEAMS} beams, -112.25..112.25 deg): {scan!r}")
        if scan.seq is not None:
            seq = scan.seq
        else:
            seq = 0 if self._last_seq is None else self._last_seq + 1
        if self._last_seq is not None and seq <= self._last_seq:
            raise ValueError(f"{self.csv_path}: seq {seq} after {self._last_seq}")
        self._last_seq = seq
        ranges = scan.filled(DROW_NO_RETURN)
        self._csv.write(f"{seq},{_fmt(scan.stamp, 6)},"
                        + ",".join(_fmt(r, self.range_decimals) for r in ranges) + "\n")
        if odom is not None:
            if self._odom is None:
                raise ValueError(f"{self.csv_path}: writer was opened without odometry")
            self._odom.write(f"{seq},{_fmt(scan.stamp, 6)},"
                             + ",".join(_fmt(v, 6) for v in odom) + "\n")
        if annotations is not None:
            for cls in self.classes:
                rp = annotations.centres.get(cls, np.zeros((0, 2)))
                self._cls[cls].write(
                    f"{seq}," + json.dumps([[round(float(r), 6), round(float(p), 6)]
                                            for r, p in rp]) + "\n")
        if gt is not None:
            if self._gt is None:
                self._gt = self.csv_path.with_name(
                    self.csv_path.name[: -len(".csv")] + GT_SUFFIX).open("w")
            self._gt.write(json.dumps(gt.to_json(), separators=(",", ":")) + "\n")
        self.n_scans += 1

    def close(self) -> None:
        for f in [self._csv, self._odom, self._gt, *self._cls.values()]:
            if f is not None and not f.closed:
                f.close()
