"""Annotated frames and their detections as flat arrays, from DROW folders, MCAP logs and JSONL.

`EvalFrames` holds every annotated frame's ground-truth centres and detections in flat arrays
with per-frame offsets, so the matcher walks frames without Python objects per detection.

Detections files (`drow-detect` JSON Lines, one line per scan) are read with the one reader of
that format, `drow_detect.detections_io` (no torch). Joining them to annotated frames: by `seq`
for DROW-format data, the line's stamp checked against the scan's (within `stamp_tolerance_s`),
which also tells apart recordings of a split that share seqs; for MCAP logs by stamp within
`stamp_tolerance_s` and equal `frame_id`. An annotated frame without a detections line is an
error: silently counting it as "no detections" would bias recall.

Classes: a detection's score for class c is ``score * p(c) / sum(p)`` (its `probs` renormalised,
so probabilities given either as a distribution or as joint values give the same number); a
detection without `probs` scores `score` for its own `class` and 0 for the others. Which
detections are candidates for class c is the protocol's `per_class` choice (`evaluation.pr`).
Detections of a class outside the evaluated ones are ignored.

Evaluation regions: an MCAP log may carry `/ground_truth/region` (`read_region`), the polygon in
the laser frame inside which its labels are complete. `EvalFrames.build` drops every label and
every detection outside it before matching (`region_keep` is the one filter, used by `drow-eval`
and `drow-eval tune` alike) and records what it dropped in `EvalFrames.region`; with
``apply_region=False`` (`--whole-scan`) it only counts them. DROW folders have no region.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drow_detect.config import DetectorConfig
from drow_detect.data.drow_dataset import DrowFormatError, Recording, read_split
from drow_detect.data.ground_truth import CLASSES, Annotations
from drow_detect.data.mcap_io import McapLog
from drow_detect.data.region import Region
from drow_detect.data.sources import recording_stream, scan_streams, stream_inputs
from drow_detect.detections_io import DetectionsFormatError, iter_lines


class EvalDataError(ValueError):
    """Evaluation inputs are malformed or do not fit together; the message says where."""


@dataclass(frozen=True)
class DetArrays:
    """Detections of one scan: xy (n, 2), score (n,), class name per detection, probs (n, K)
    over `CLASSES` (NaN row: none given); `tag` (n,) an optional integer per detection that
    the region and don't-care filters carry along (so a caller can tell which survived;
    `EvalFrames.det_tag`)."""

    xy: np.ndarray
    score: np.ndarray
    cls: tuple[str, ...]
    probs: np.ndarray
    tag: np.ndarray | None = None

    def keep(self, mask: np.ndarray) -> "DetArrays":
        """The detections where `mask` is true, tags included."""
        return DetArrays(self.xy[mask], self.score[mask],
                         tuple(c for c, k in zip(self.cls, mask) if k), self.probs[mask],
                         None if self.tag is None else self.tag[mask])

    @classmethod
    def empty(cls) -> "DetArrays":
        return cls(np.zeros((0, 2)), np.zeros(0), (), np.zeros((0, len(CLASSES))))

    @classmethod
    def from_detections(cls, dets: Sequence[Any]) -> "DetArrays":
        """From objects with x, y, score, cls and probs (e.g. `drow_detect.detection.Detection`)."""
        if not dets:
            return cls.empty()
        probs = np.full((len(dets), len(CLASSES)), np.nan)
        for i, d in enumerate(dets):
            if d.probs:
                probs[i] = [float(d.probs.get(c, 0.0)) for c in CLASSES]
        return cls(np.array([[d.x, d.y] for d in dets], dtype=np.float64),
                   np.array([d.score for d in dets], dtype=np.float64),
                   tuple(d.cls for d in dets), probs)


@dataclass(frozen=True)
class AnnotatedFrame:
    """One annotated scan: a label for messages, its identity and its annotations."""

    label: str
    seq: int | None
    stamp: float | None
    frame_id: str
    annotations: Annotations


# -- evaluation regions -------------------------------------------------------------------


def region_keep(region: Region | None, xy: np.ndarray) -> np.ndarray:
    """(n,) bool: which points xy (n, 2) of a frame are scored, i.e. lie inside `region` (or on
    its edge); all of them without a region. The evaluation's one region filter."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if region is None:
        return np.ones(len(xy), dtype=bool)
    return region.contains(xy)


@dataclass(frozen=True)
class RegionSummary:
    """The evaluation region(s) of an `EvalFrames` and what lay outside them (evaluated classes
    only): with `applied` those labels and detections were dropped before matching, without
    (whole scan) they were scored and only counted. Totals are before dropping."""

    regions: tuple[Region, ...]
    applied: bool
    n_frames: int  # frames that had a region
    labels_total: int
    labels_outside: int
    detections_total: int
    detections_outside: int

    @staticmethod
    def pooled(parts: Sequence["RegionSummary"]) -> "RegionSummary":
        """Several evaluations' summaries as one: the counts summed, each distinct region (frame
        and polygon) once."""
        if len({x.applied for x in parts}) > 1:
            raise ValueError("cannot pool region summaries of which some applied the region and "
                             "some ignored it (--whole-scan)")
        regions: dict[tuple, Region] = {}
        for part in parts:
            for r in part.regions:
                regions.setdefault((r.frame_id, np.asarray(r.polygon).tobytes()), r)
        return RegionSummary(
            tuple(regions.values()), parts[0].applied, sum(x.n_frames for x in parts),
            sum(x.labels_total for x in parts), sum(x.labels_outside for x in parts),
            sum(x.detections_total for x in parts), sum(x.detections_outside for x in parts))

    def to_json(self) -> dict:
        one = len(self.regions) == 1
        fids = [r.frame_id for r in self.regions]
        verts = [int(len(r.polygon)) for r in self.regions]
        return {"applied": self.applied,
                "frame_id": fids[0] if one else fids,
                "vertices": verts[0] if one else verts,
                "frames": self.n_frames,
                "labels_total": self.labels_total,
                "labels_outside": self.labels_outside,
                "labels_dropped": self.labels_outside if self.applied else 0,
                "detections_total": self.detections_total,
                "detections_outside": self.detections_outside,
                "detections_dropped": self.detections_outside if self.applied else 0}

    def describe(self) -> str:
        """One line for report.md."""
        shape = "; ".join(f"polygon of {len(r.polygon)} vertices in frame `{r.frame_id}`"
                          for r in self.regions)
        counts = (f"{self.labels_outside} of {self.labels_total} labels and "
                  f"{self.detections_outside} of {self.detections_total} detections "
                  f"lay outside it")
        if self.applied:
            return (f"applied ({shape}, `/ground_truth/region`): {counts} and were dropped "
                    f"before matching")
        return f"ignored (`--whole-scan`; {shape}): {counts} and were scored"


def read_region(path: str | Path) -> Region | None:
    """The evaluation region of `path`: an MCAP log's `/ground_truth/region`, else None (DROW
    folders and recordings have none)."""
    return McapLog(path).region() if is_mcap(path) else None


def check_region_frame(region: Region | None, frame_id: str, where: str) -> Region | None:
    """`region` for a frame of laser `frame_id`; an error when the region lies in another frame
    (there is no transform between lasers here)."""
    if region is not None and region.frame_id and frame_id and region.frame_id != frame_id:
        raise EvalDataError(f"{where}: the evaluation region is in frame '{region.frame_id}', "
                            f"this annotated scan in '{frame_id}'; choose that laser's data or "
                            f"score the whole scan (--whole-scan)")
    return region


@dataclass(frozen=True)
class EvalFrames:
    """All frames of an evaluation as flat arrays; rows of frame f are ``start[f]:start[f+1]``.

    gt_cls / det_cls index `classes`; det_class_score (D, C) is each detection's score for each
    evaluated class (see the module doc). `region`: the evaluation region(s) used and what lay
    outside (None when no frame had one).
    """

    classes: tuple[str, ...]
    labels: tuple[str, ...]
    gt_xy: np.ndarray
    gt_cls: np.ndarray
    gt_start: np.ndarray
    det_xy: np.ndarray
    det_score: np.ndarray
    det_cls: np.ndarray
    det_class_score: np.ndarray
    det_start: np.ndarray
    region: RegionSummary | None = None
    det_tag: np.ndarray | None = None  # (D,) `DetArrays.tag`s, where every frame had them

    @property
    def n_frames(self) -> int:
        return len(self.labels)

    @property
    def gt_frame(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_frames), np.diff(self.gt_start))

    @property
    def det_frame(self) -> np.ndarray:
        return np.repeat(np.arange(self.n_frames), np.diff(self.det_start))

    @classmethod
    def build(cls, classes: Sequence[str], frames: Iterable[tuple[str, Annotations, DetArrays]],
              region: Region | None | Sequence[Region | None] = None,
              apply_region: bool = True) -> "EvalFrames":
        """From (label, annotations, detections) per frame, keeping only `classes`.

        `region`: one evaluation region for every frame, or one (or None) per frame; labels and
        detections outside it are dropped (`region_keep`), or with ``apply_region=False`` only
        counted in `EvalFrames.region`.
        """
        classes = tuple(classes)
        k_of = {c: CLASSES.index(c) for c in classes}
        per_frame = (itertools.repeat(region) if region is None or isinstance(region, Region)
                     else iter(region))
        labels: list[str] = []
        gxy, gcls, gn, dxy, dscore, dcls, dcs, dn = [], [], [], [], [], [], [], []
        dtag: list[np.ndarray] | None = []
        seen: dict[int, Region] = {}
        n_reg = g_tot = g_out = d_tot = d_out = 0
        sentinel = object()
        for label, ann, det in frames:
            reg = next(per_frame, sentinel)
            if reg is sentinel:
                raise ValueError("EvalFrames.build: fewer regions than frames")
            labels.append(label)
            g_xy = [ann.xy(c) for c in classes]
            g_ci = [np.full(len(xy), ci, dtype=np.intp) for ci, xy in enumerate(g_xy)]
            g_xy_all = np.concatenate(g_xy).reshape(-1, 2) if g_xy else np.zeros((0, 2))
            g_ci_all = np.concatenate(g_ci) if g_ci else np.zeros(0, np.intp)
            keep = np.array([c in k_of for c in det.cls], dtype=bool)
            if reg is not None:
                seen.setdefault(id(reg), reg)  # type: ignore[arg-type]
                g_in = region_keep(reg, g_xy_all)  # type: ignore[arg-type]
                d_in = region_keep(reg, det.xy) & keep  # type: ignore[arg-type]
                n_reg += 1
                g_tot += len(g_in)
                g_out += int((~g_in).sum())
                d_tot += int(keep.sum())
                d_out += int(keep.sum() - d_in.sum())
                if apply_region:
                    g_xy_all, g_ci_all, keep = g_xy_all[g_in], g_ci_all[g_in], d_in
            gxy.append(g_xy_all)
            gcls.append(g_ci_all)
            gn.append(len(g_ci_all))
            ci = np.array([classes.index(c) for c, k in zip(det.cls, keep) if k], dtype=np.intp)
            score = det.score[keep]
            probs = det.probs[keep]
            total = probs.sum(axis=1) if probs.size else np.zeros(len(score))
            cols = np.array([k_of[c] for c in classes], dtype=np.intp)
            has = np.isfinite(total) & (total > 0)
            own = np.eye(len(classes))[ci] if len(ci) else np.zeros((0, len(classes)))
            frac = np.where(has[:, None], probs[:, cols] / np.where(has, total, 1.0)[:, None],
                            own)
            dxy.append(det.xy[keep])
            dscore.append(score)
            dcls.append(ci)
            dcs.append(score[:, None] * frac)
            dn.append(len(score))
            if det.tag is None and len(det.score):
                dtag = None  # a frame without detections needs no tags
            elif dtag is not None:
                dtag.append(np.zeros(0, np.int64) if det.tag is None
                            else np.asarray(det.tag)[keep])
        if region is not None and not isinstance(region, Region) \
                and next(per_frame, sentinel) is not sentinel:
            raise ValueError("EvalFrames.build: more regions than frames")
        summary = (RegionSummary(tuple(seen.values()), apply_region, n_reg, g_tot, g_out, d_tot,
                                 d_out) if seen else None)
        c_n = len(classes)
        return cls(
            classes, tuple(labels),
            np.concatenate(gxy).reshape(-1, 2) if gxy else np.zeros((0, 2)),
            np.concatenate(gcls) if gcls else np.zeros(0, np.intp),
            np.concatenate([[0], np.cumsum(gn, dtype=np.intp)]).astype(np.intp),
            np.concatenate(dxy).reshape(-1, 2) if dxy else np.zeros((0, 2)),
            np.concatenate(dscore) if dscore else np.zeros(0),
            np.concatenate(dcls) if dcls else np.zeros(0, np.intp),
            np.concatenate(dcs).reshape(-1, c_n) if dcs else np.zeros((0, c_n)),
            np.concatenate([[0], np.cumsum(dn, dtype=np.intp)]).astype(np.intp), summary,
            (np.concatenate(dtag).astype(np.int64) if dtag else np.zeros(0, np.int64))
            if dtag is not None else None)


def pooled(frames: Sequence[EvalFrames]) -> EvalFrames:
    """Several `EvalFrames` with the same classes as one (several logs of one evaluation; their
    region summaries pooled, `RegionSummary.pooled`)."""
    if not frames:
        raise ValueError("nothing to pool")
    classes = frames[0].classes
    for f in frames:
        if f.classes != classes:
            raise ValueError(f"cannot pool frames of classes {f.classes} and {classes}")

    def offsets(starts: list[np.ndarray]) -> np.ndarray:
        out, base = [np.zeros(1, np.intp)], 0
        for s in starts:
            out.append(s[1:] + base)
            base += int(s[-1])
        return np.concatenate(out).astype(np.intp)

    summaries = [f.region for f in frames if getattr(f, "region", None) is not None]
    kw = {"region": RegionSummary.pooled(summaries)} if summaries else {}
    return dataclasses.replace(
        frames[0], labels=tuple(l for f in frames for l in f.labels),
        gt_xy=np.concatenate([f.gt_xy for f in frames]),
        gt_cls=np.concatenate([f.gt_cls for f in frames]),
        gt_start=offsets([f.gt_start for f in frames]),
        det_xy=np.concatenate([f.det_xy for f in frames]),
        det_score=np.concatenate([f.det_score for f in frames]),
        det_cls=np.concatenate([f.det_cls for f in frames]),
        det_class_score=np.concatenate([f.det_class_score for f in frames]),
        det_start=offsets([f.det_start for f in frames]),
        det_tag=(np.concatenate([f.det_tag for f in frames])
                 if all(f.det_tag is not None for f in frames) else None), **kw)



# -- detections JSON Lines ------------------------------------------------------------------


@dataclass(frozen=True)
class DetLine:
    """One parsed line of a detections file, with where it came from."""

    seq: int | None
    stamp: float
    frame_id: str
    dets: DetArrays
    where: str


def detection_files(path: str | Path) -> list[Path]:
    """The file itself, or every ``*.jsonl`` of a folder (sorted)."""
    path = Path(path)
    if path.is_dir():
        files = sorted(path.glob("*.jsonl"))
        if not files:
            raise FileNotFoundError(f"{path}: no *.jsonl detection files in this folder")
        return files
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such detections file")
    return [path]


def read_detection_lines(path: str | Path) -> Iterator[DetLine]:
    """Every line of a detections file (or folder of them), read with the one detections reader
    (`drow_detect.detections_io`, which checks every value and needs no torch), the detections
    of each line as flat arrays; errors name the file and line."""
    for file in detection_files(path):
        try:
            for lineno, item in iter_lines(file, CLASSES):
                yield DetLine(item.seq, item.stamp, item.frame_id,
                              DetArrays.from_detections(item.detections), f"{file}:{lineno}")
        except DetectionsFormatError as exc:
            raise EvalDataError(str(exc)) from None


# -- annotated frames -----------------------------------------------------------------------


def is_mcap(path: str | Path) -> bool:
    return Path(path).suffix.lower() == ".mcap"


def drow_recordings(split: str | Path) -> list[Recording]:
    """The recordings of a DROW-format split folder."""
    return read_split(split)


def _recording_stamps(rec: Recording) -> dict[int, float]:
    """seq -> stamp of every scan of a recording (`Recording.stamps`; errors name file:line)."""
    try:
        return dict(rec.stamps())
    except DrowFormatError as exc:
        raise EvalDataError(str(exc)) from None


def drow_frames(recordings: Sequence[Recording]) -> list[AnnotatedFrame]:
    """Annotated frames of DROW recordings (by recording, then seq), stamps from the csv."""
    out = []
    for rec in recordings:
        stamps = _recording_stamps(rec)
        for seq in sorted(rec.annotations):
            if seq not in stamps:
                raise EvalDataError(f"{rec.csv_path}: annotated seq {seq} has no scan")
            out.append(AnnotatedFrame(f"{rec.stem}:{seq}", seq, stamps[seq], "laser",
                                      rec.annotations[seq]))
    return out


def mcap_frames(path: str | Path) -> list[AnnotatedFrame]:
    """Annotated frames of an MCAP log with annotation topics (stamp order as in the log)."""
    frames = [AnnotatedFrame(f"{frame_id}@{stamp:.6f}", ann.seq, stamp, frame_id, ann)
              for stamp, frame_id, ann in McapLog(path).annotations()]
    if not frames:
        raise EvalDataError(f"{path}: no annotation topics (/ground_truth/annotations/<class>)")
    return frames


def join_drow(frames: Sequence[AnnotatedFrame], lines: Iterable[DetLine],
              tolerance: float) -> list[DetArrays]:
    """Detections of each annotated DROW frame: the line with its seq, checked (and, where
    recordings share seqs, chosen) by the scan stamp within `tolerance` seconds."""
    by_seq: dict[int, list[DetLine]] = {}
    for ln in lines:
        if ln.seq is None:
            raise EvalDataError(f"{ln.where}: seq is null; DROW frames are joined by seq")
        by_seq.setdefault(ln.seq, []).append(ln)
    out, missing, off = [], [], []
    for fr in frames:
        cands = by_seq.get(fr.seq, [])  # type: ignore[arg-type]
        near = [c for c in cands if abs(c.stamp - fr.stamp) <= tolerance]  # type: ignore[operator]
        if len(near) > 1:
            raise EvalDataError(f"{fr.label}: {len(near)} detection lines with its seq and stamp "
                                f"({near[0].where}, {near[1].where})")
        if near:
            out.append(near[0].dets)
        elif cands:
            off.append(f"{fr.label} (scan stamp {fr.stamp:.6f}, {cands[0].where} has "
                       f"{cands[0].stamp:.6f})")
        else:
            missing.append(fr.label)
    if missing or off:
        raise EvalDataError(
            f"{len(missing) + len(off)} of {len(frames)} annotated frames have no detections "
            f"line" + (f" (first: {missing[0]})" if missing else "")
            + (f"; {len(off)} only with another stamp, i.e. from another recording "
               f"(first: {off[0]})" if off else ""))
    return out


def join_by_stamp(frames: Sequence[AnnotatedFrame], lines: Iterable[DetLine],
                  tolerance: float) -> list[DetArrays]:
    """Detections of each annotated frame: the line of the same frame_id nearest in stamp,
    within `tolerance` seconds."""
    per_frame_id: dict[str, list[DetLine]] = {}
    for ln in lines:
        per_frame_id.setdefault(ln.frame_id, []).append(ln)
    index = {}
    for fid, lns in per_frame_id.items():
        lns.sort(key=lambda x: x.stamp)
        index[fid] = (np.array([x.stamp for x in lns]), lns)
    out, missing = [], []
    for fr in frames:
        got = index.get(fr.frame_id)
        if got is None:
            missing.append(fr.label)
            continue
        st, lns = got
        k = int(np.searchsorted(st, fr.stamp))
        best = min((j for j in (k - 1, k) if 0 <= j < len(st)),
                   key=lambda j: abs(st[j] - fr.stamp))  # type: ignore[operator]
        if abs(st[best] - fr.stamp) > tolerance:  # type: ignore[operator]
            missing.append(fr.label)
            continue
        out.append(lns[best].dets)
    if missing:
        raise EvalDataError(f"{len(missing)} of {len(frames)} annotated frames have no "
                            f"detections line within {tolerance * 1e3:g} ms and with the same "
                            f"frame_id (first: {missing[0]})")
    return out


def annotated_classes(frames: Sequence[AnnotatedFrame], wanted: Sequence[str]) -> tuple[str, ...]:
    """The classes of `wanted` that every frame annotates (a class absent from a frame's
    annotations was not annotated there and cannot be evaluated on it)."""
    have = set(CLASSES)
    for fr in frames:
        have &= set(fr.annotations.centres)
    out = tuple(c for c in wanted if c in have)
    if not out:
        raise EvalDataError(f"none of the classes {list(wanted)} is annotated on every frame")
    return out


# -- detections computed on the fly ---------------------------------------------------------


def drow_scans(recordings: Sequence[Recording], frames: Sequence[AnnotatedFrame],
               config: DetectorConfig | None = None) -> Iterator[tuple[Any, Any]]:
    """(scan, inputs) of `drow_frames(recordings)`, in the same order (streamed from the csv
    files); inputs are None, or for a temporal detector `config` the scan's input ranges
    (its past scans re-projected with the recording's odometry)."""
    it = iter(frames)
    temporal = config is not None and config.temporal.scans > 1
    for rec in recordings:
        pairs = (stream_inputs(recording_stream(rec, True), config) if temporal  # type: ignore[arg-type]
                 else ((scan, ann, None) for scan, ann in rec.annotated_scans()))
        for scan, _, inputs in pairs:
            fr = next(it, None)
            if fr is None or fr.label != f"{rec.stem}:{scan.seq}":
                raise EvalDataError(f"{rec.csv_path}: annotated seq "
                                    f"{fr.seq if fr else '?'} has no scan in the csv file")
            yield scan, inputs
    rest = next(it, None)
    if rest is not None:
        raise EvalDataError(f"{rest.label}: annotated seq has no scan in its csv file")


def mcap_scans(path: str | Path, frames: Sequence[AnnotatedFrame], tolerance: float,
               topic: str | None = None) -> list[Any]:
    """For each annotated frame the scan of the same frame_id nearest in stamp (within
    `tolerance`), from `topic` or from every LaserScan topic of the log."""
    log = McapLog(path)
    topics = [topic] if topic is not None else log.scan_topics()
    if not topics:
        raise EvalDataError(f"{path}: no LaserScan topic to run the detector on")
    want: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for fid in {fr.frame_id for fr in frames}:
        idx = np.array([i for i, fr in enumerate(frames) if fr.frame_id == fid])
        st = np.array([frames[i].stamp for i in idx], dtype=np.float64)
        order = np.argsort(st)
        want[fid] = st[order], idx[order]
    found: list[Any] = [None] * len(frames)
    best = np.full(len(frames), np.inf)
    for t in topics:
        for scan in log.scans(t):
            got = want.get(scan.frame_id)
            if got is None:
                continue
            st, idx = got
            k = int(np.searchsorted(st, scan.stamp))
            for j in (k - 1, k):
                if 0 <= j < len(st):
                    dt = abs(st[j] - scan.stamp)
                    if dt <= tolerance and dt < best[idx[j]]:
                        best[idx[j]] = dt
                        found[idx[j]] = scan
    missing = [frames[i].label for i, s in enumerate(found) if s is None]
    if missing:
        raise EvalDataError(f"{path}: {len(missing)} annotated frames have no scan of the same "
                            f"frame_id within {tolerance * 1e3:g} ms (first: {missing[0]})")
    return found


def mcap_inputs(path: str | Path, scans: Sequence[Any], config: DetectorConfig,
                topic: str | None = None, odom_topic: str | None = None,
                stationary: bool = False) -> list[Any]:
    """The input ranges of a temporal detector for each of `scans` (from `mcap_scans`): one more
    pass over the log's scan topic with its odometry, feeding every scan to the history."""
    index = {(s.frame_id, s.stamp): i for i, s in enumerate(scans)}
    out: list[Any] = [None] * len(scans)
    for stream in scan_streams(path, True, topic, odom_topic, stationary=stationary):
        for scan, _, inputs in stream_inputs(
                stream, config, want=lambda sc, ann: (sc.frame_id, sc.stamp) in index):
            out[index[(scan.frame_id, scan.stamp)]] = inputs
    missing = sum(x is None for x in out)
    if missing:
        raise EvalDataError(f"{path}: {missing} annotated scans are not on the scan topic "
                            f"{topic or '(the only one)'}; a temporal detector reads one topic")
    return out


def run_detector(detector: Any, items: Iterable[tuple[Any, Any]], n: int, batch: int,
                 progress: bool = False) -> list[DetArrays]:
    """`Detector.stream` over (scan, inputs) pairs in batches of `batch` scans (inputs:
    None for a single-scan detector), as arrays."""
    from tqdm import tqdm
    out: list[DetArrays] = []
    with tqdm(total=n, desc="detecting", unit="scan", disable=not progress) as bar:
        for _, _, dets in detector.stream(((s, x, None) for s, x in items), batch):
            out.append(DetArrays.from_detections(dets))
            bar.update(1)
    return out
