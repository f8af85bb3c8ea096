"""`drow-eval compare`: single-scan against tracked precision/recall on the same annotated scans.

    drow-eval compare --data LOG.mcap|FOLDER --out DIR [--model CKPT] [--fusion-config YAML]
                      [--config EVAL_YAML] [--whole-scan] [--bootstrap N] [--no-plots] [-q]

Each MCAP log runs once through the perception pipeline (`fusion.Pipeline`, as `drow-run` does:
the log's lasers, mounts and odometry). On every annotated scan three sets of detections are
scored with the same matcher and the same evaluation region:

- ``single``: the detector's own detections of that scan (every one, as `drow-detect --all`);
- ``tracked``: the tracks the pipeline publishes right after that scan (causal: nothing from
  later scans; confirmed and coasting tracks, no tentative ones, no raw detections), moved into
  the scan's laser frame, each scored by its confidence times its class belief;
- ``tracked_gnn``: the same with the tracker reduced to one hypothesis (k = 1, global nearest
  neighbour), fed the very same detections (the detector is not run twice).

Scored scans: every scan of a simulated log's full ground truth (`/ground_truth/objects`; the
DROW protocol annotates only 5 %), else the annotated scans (the real labelled files label
every scan inside their region); `--annotated-only` restricts to the annotated ones.

Where the log gives object identities (`/ground_truth/objects`), `mot` holds CLEAR MOT, IDF1,
HOTA and the rates of `evaluation.mot` for both trackers at 0.5 and 0.75 m, per contiguous
segment (a gap over 1 s starts a new one) and pooled.

Don't care: the objects a simulated log lists as in view but unlabelled (too few returns:
occluded, far; `GtFrame.unlabelled`) take, each, one detection or track that no labelled object
could have (`evaluation.dont_care`): neither right nor wrong. `strict` scores them as objects to
find; both are reported, for PR and MOT. `by_kind` scores the objects a tracker should help
with apart (`just_born`, `after_gap`, `sparse`, `standing`, `other`: `evaluation.dont_care.object_kinds`),
each with the others' objects as don't care.

metrics.json holds the three blocks (each as `drow-eval` writes one) and the differences of
AP, with a paired block bootstrap over the scored scans (the same resample for both sides;
blocks of `--block-scans` consecutive scans, as scans in a row are not independent) giving a
95 % interval for each difference; `mot_differences` gives MOTA, IDF1 and ID switches of the
MHT minus the one-hypothesis tracker with intervals from pieces of the logs resampled alike. Why a scan may be missing on the pipeline side (its laser
has no mount, no odometry at its stamp) is counted: such scans are scored with no detections
on every side alike.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drow_detect.data.ground_truth import CLASSES, Annotations, GtFrame
from drow_detect.data.mcap_io import McapLog
from drow_detect.data.ros_convert import GT_OBJECTS_TOPIC
from drow_detect.data.sources import mcap_folder
from drow_detect.outputs import check_output_folder, report_errors
from drow_detect.poses import Pose
from drow_track.types import Track
from evaluation.calibrate import plot_reliability, reliability
from evaluation.config import EvaluationConfig, load_evaluation_config
from evaluation.frames import (AnnotatedFrame, DetArrays, EvalDataError, EvalFrames,
                               annotated_classes, check_region_frame, is_mcap, mcap_frames,
                               pooled, read_region, region_keep)
from evaluation.dont_care import KINDS, object_kinds, without_dont_care
from evaluation.fp_sources import report_lines as fp_source_lines
from evaluation.fp_sources import sources as fp_sources
from evaluation.mot import MotFrame, ReportedTrack, TruthObject, pool, score_recording
from evaluation.pr import AGNOSTIC, ModeMatches, average_precision, max_recall, pr_curve
from evaluation.report import EvaluationResult, evaluate, metrics, radius_key

log = logging.getLogger("drow-eval")

MODES = ("single", "tracked", "tracked_gnn")
"""The three scored sets (see the module doc), in report order."""
MOT_MODES = ("tracked", "tracked_gnn")
MOT_RADII = (0.5, 0.75)


@dataclass
class LogRun:
    """One log's annotated frames and, per mode, their detections (laser frame)."""

    path: Path
    frames: list[AnnotatedFrame]
    dets: dict[str, list[DetArrays]]
    counters: dict[str, dict[str, int]]  # per tracker run: the pipeline's counters
    missing: int  # annotated scans the pipeline did not process
    mot: dict[str, list[MotFrame]]  # per tracked mode: the scans with object identities
    truth: list[GtFrame | None]  # per frame its full ground truth (None: annotations only)
    kinds: list[dict[int, str]]  # per frame the kind of each labelled object (`object_kinds`)
    published: list[tuple[float, list[Track]]] = field(default_factory=list)
    """Per frame the MHT's scan stamp and published tracks (NaN, []: the pipeline had no step);
    `tracked` detections are these tracks in order, tagged with their index."""

    def view(self, mode: str, radius: float, kind: str | None = None, strict: bool = False
             ) -> tuple[list[AnnotatedFrame], list[DetArrays]]:
        """Frames and `mode`'s detections as scored: with the unlabelled objects as don't care
        (unless `strict`); with `kind`, only that kind's objects labelled, the others don't care
        too (a frame without full ground truth then scores nothing). What a don't-care object
        takes is decided at `radius` (the headline radius) for every radius scored."""
        if strict and kind is None:
            return self.frames, self.dets[mode]
        frames, dets = [], []
        for fr, det, gt, kinds in zip(self.frames, self.dets[mode], self.truth, self.kinds):
            if gt is None:  # annotations only: no unlabelled objects, no kinds to score apart
                frames.append(fr if kind is None else
                              replace(fr, annotations=Annotations.from_objects(fr.seq or 0, [])))
                dets.append(det if kind is None else DetArrays.empty())
                continue
            labelled = [o for o in gt.objects if kind is None or kinds.get(o.id) == kind]
            other = [o for o in gt.objects if kind is not None and kinds.get(o.id) != kind]
            frames.append(fr if kind is None else
                          replace(fr, annotations=Annotations.from_objects(fr.seq or 0, labelled)))
            dets.append(without_dont_care(det, labelled, [*other, *gt.unlabelled], radius))
        return frames, dets


def _in_laser(tracks: Sequence[Track], laser_pose: Pose) -> tuple[np.ndarray, np.ndarray]:
    """Tracks' positions and velocities (N, 2) each, from odom into the laser frame at
    `laser_pose` (velocities turned into the laser's axes)."""
    pos = np.array([t.position for t in tracks], dtype=np.float64).reshape(-1, 2)
    vel = np.array([t.velocity for t in tracks], dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(laser_pose[2]), math.sin(laser_pose[2])
    rot = np.array([[c, s], [-s, c]])  # R(-phi)
    return (pos - np.array(laser_pose[:2])) @ rot.T, vel @ rot.T


def tracks_in_laser(tracks: Sequence[Track], laser_pose: Pose) -> DetArrays:
    """Tracks (odom) as detections in the laser frame at `laser_pose`: score = confidence,
    class = most probable class, probs = the class belief over `CLASSES` (so a class's score
    is confidence times belief, as `EvalFrames` forms it)."""
    if not tracks:
        return DetArrays.empty()
    xy, _ = _in_laser(tracks, laser_pose)
    probs = np.array([[float(t.class_probs.get(c, 0.0)) for c in CLASSES] for t in tracks])
    return DetArrays(xy, np.array([float(t.confidence) for t in tracks]),
                     tuple(t.class_name for t in tracks), probs, np.arange(len(tracks)))


def _pipeline(log_path: Path, fusion_cfg, detector, tracker_cfg, known=None, progress=None):
    """Every StepResult of the log through a fresh pipeline, and its counters."""
    from drow_track.tracker import Tracker
    from fusion.pipeline import Pipeline
    from fusion.replay import Replay, plan_log

    mcap = McapLog(log_path)
    plan = plan_log(mcap, fusion_cfg)
    for note in plan.notes:
        log.warning("%s: %s", log_path, note)
    pipe = Pipeline(fusion_cfg, detector=detector, tracker=Tracker(tracker_cfg),
                    mounts=plan.mounts, stationary=plan.odometry == "stationary")
    replay = Replay(mcap, fusion_cfg, pipe, plan)
    out = []
    for results in replay.results(progress=progress, detections=known):
        out += results
    out += pipe.flush()
    return out, dict(pipe.counters)


def scored_frames(log_path: Path, annotated_only: bool = False
                  ) -> tuple[list[AnnotatedFrame], list[GtFrame | None]]:
    """The frames to score, with their full ground truth where the log has one (object ids and
    velocities, for MOT): every scan of `/ground_truth/objects` (simulated logs and the real
    labelled files carry it: their labelled objects), else (or with `annotated_only`) the
    annotated scans (`/ground_truth/annotations/<class>`, the DROW protocol's share)."""
    mcap = McapLog(log_path)
    if not annotated_only and GT_OBJECTS_TOPIC in mcap.topics():
        gts = list(mcap.ground_truth())
        if gts:
            return ([AnnotatedFrame(f"{fid}@{stamp:.6f}", gt.seq, stamp, fid,
                                    Annotations.from_objects(gt.seq, gt.objects))
                     for stamp, fid, gt in gts], [gt for _, _, gt in gts])
    frames = mcap_frames(log_path)
    return frames, [None] * len(frames)


def _refuse_untracked(log_path: Path, counters: dict) -> None:
    """A log none of whose scans reached the tracker is an error, not a report of zeros (as
    `drow-run`): the single-scan side would score nothing either."""
    if counters.get("scans") and not counters.get("tracked"):
        why = {k: v for k, v in sorted(counters.items()) if k not in ("scans", "tracked") and v}
        raise ValueError(f"{log_path}: none of the {counters['scans']} scans could be tracked "
                         f"(dropped: {why}); give the lasers' mounts (and odometry.source: "
                         f"stationary for a standing robot) in --fusion-config, as "
                         f"config/fusion_labelled.yaml does for the real labelled files")


def run_log(log_path: Path, fusion_cfg, detector, tracker_cfg, tolerance: float,
            progress: bool = False, annotated_only: bool = False,
            whole_scan: bool = False, gnn: bool = True) -> LogRun:
    """One log: the MHT pipeline run, the GNN run on the same detections (unless not `gnn`:
    `tracked_gnn` then has no tracks), joined to the scored frames (`scored_frames`) by
    (laser frame, stamp within `tolerance`)."""
    frames, gts = scored_frames(log_path, annotated_only)
    mcap = McapLog(log_path)
    n_scans = sum(mcap.topics()[t].count or 0 for t in mcap.scan_topics())
    runs, counters = {}, {}
    known: dict[tuple[str, float], list] = {}
    modes = (("tracked", tracker_cfg), ("tracked_gnn", tracker_cfg.gnn()))
    for mode, cfg in modes if gnn else modes[:1]:
        with tqdm(total=n_scans or None, unit="scan", desc=f"{log_path.name} {mode}",
                  disable=not progress) as bar:
            results, counters[mode] = _pipeline(log_path, fusion_cfg, detector, cfg,
                                                known if mode != "tracked" else None, bar)
        if mode == "tracked":
            _refuse_untracked(log_path, counters[mode])
            known = {(r.topic, r.scan.stamp): r.detections for r in results}
        runs[mode] = results
    by_frame: dict[str, list] = {}
    for r in runs["tracked"]:
        by_frame.setdefault(r.scan.frame_id, []).append(r)
    by_step = {(r.topic, r.scan.stamp): r for r in runs.get("tracked_gnn", ())}
    dets: dict[str, list[DetArrays]] = {m: [] for m in MODES}
    mot: dict[str, list[MotFrame]] = {m: [] for m in MOT_MODES}
    region = None if whole_scan else read_region(log_path)
    missing = 0
    published: list[tuple[float, list[Track]]] = []
    for fr, gt in zip(frames, gts):
        cands = by_frame.get(fr.frame_id, [])
        r = min(cands, key=lambda c: abs(c.scan.stamp - fr.stamp), default=None)
        if r is None or abs(r.scan.stamp - fr.stamp) > tolerance:
            missing += 1
            for m in MODES:
                dets[m].append(DetArrays.empty())
            published.append((math.nan, []))
            continue
        published.append((r.scan.stamp, r.tracks))
        g = by_step.get((r.topic, r.scan.stamp))
        steps = {"tracked": r, "tracked_gnn": g}
        dets["single"].append(DetArrays.from_detections(r.detections))
        for m in MOT_MODES:
            st = steps[m]
            dets[m].append(DetArrays.empty() if st is None
                           else tracks_in_laser(st.tracks, st.laser_pose))
            if gt is not None and st is not None:
                mot[m].append(mot_frame(fr.stamp, gt, st.tracks, st.laser_pose, region))
    kinds: list[dict[int, str]] = [{} for _ in frames]
    for fid in {fr.frame_id for fr in frames}:  # one laser's scans at a time, in stamp order
        idx = sorted((i for i, fr in enumerate(frames) if fr.frame_id == fid),
                     key=lambda i: frames[i].stamp or 0.0)
        for i, k in zip(idx, object_kinds([(frames[i].stamp or 0.0, gts[i]) for i in idx])):
            kinds[i] = k
    return LogRun(log_path, frames, dets, counters, missing, mot, gts, kinds, published)


def mot_frame(stamp: float, gt: GtFrame, tracks: Sequence[Track], laser_pose: Pose,
              region=None) -> MotFrame:
    """One scan for MOT, in its laser frame (its pose in odom kept, for the track jumps): the
    labelled objects (ids, velocities) and the published tracks (velocities turned into the
    laser's axes, as the ground truth gives the objects' odom velocities), both restricted to the
    evaluation region where there is one; the unlabelled objects in view are don't care."""
    objs = [TruthObject(o.id, o.x, o.y, o.vx, o.vy, o.cls) for o in gt.objects] + [
        TruthObject(o.id, o.x, o.y, o.vx, o.vy, o.cls, dont_care=True) for o in gt.unlabelled]
    xy, v = _in_laser(tracks, laser_pose)
    trks = [ReportedTrack(t.id, float(p[0]), float(p[1]), float(w[0]), float(w[1]),
                          t.class_name) for t, p, w in zip(tracks, xy, v)]
    if region is not None:
        keep_o = region_keep(region, np.array([[o.x, o.y] for o in objs]).reshape(-1, 2))
        keep_t = region_keep(region, np.array([[t.x, t.y] for t in trks]).reshape(-1, 2))
        objs = [o for o, k in zip(objs, keep_o) if k]
        trks = [t for t, k in zip(trks, keep_t) if k]
    return MotFrame(stamp, tuple(objs), tuple(trks),
                    tuple(float(v) for v in laser_pose[:3]))


def mot_summary(runs: Sequence[LogRun], mode: str, radius: float, strict: bool = False
                ) -> dict | None:
    """MOT of `mode` at `radius` over every log with object identities, per contiguous segment
    (a gap over 1 s starts a new one) and pooled; None where no log has identities. `strict`:
    the unlabelled objects count as objects to track."""
    results = [score_recording(r.mot[mode], radius, strict=strict)
               for r in runs if r.mot.get(mode)]
    if not results:
        return None
    return {k: (v if math.isfinite(v) else None) for k, v in pool(results).summary().items()}


def mot_chunks(frames: Sequence[MotFrame], chunk_s: float, t0: float | None = None
               ) -> dict[int, list[MotFrame]]:
    """`frames` cut into consecutive `chunk_s`-second pieces from `t0` (default: the first
    frame's stamp; key: the piece's index)."""
    if not frames:
        return {}
    t0 = frames[0].stamp if t0 is None else t0
    out: dict[int, list[MotFrame]] = {}
    for f in frames:
        out.setdefault(int((f.stamp - t0) // chunk_s), []).append(f)
    return out


def scan_period(runs: Sequence[LogRun]) -> float:
    """The median step between consecutive scored scans (s; 1/13 s where there is none)."""
    steps = [b.stamp - a.stamp for r in runs for a, b in zip(r.frames, r.frames[1:])
             if a.stamp is not None and b.stamp is not None and b.stamp > a.stamp]
    return float(np.median(steps)) if steps else 1.0 / 13.0


MOT_COUNTS = ("num_objects", "num_misses", "num_false_positives", "num_switches", "idtp",
              "idfp", "idfn")


def _mot_stats(c: np.ndarray) -> dict[str, float]:
    """MOTA, IDF1 and switches from summed counts (rows as MOT_COUNTS)."""
    gt, fn, fp, sw, idtp, idfp, idfn = c
    return {"mota": 1.0 - (fn + fp + sw) / gt if gt else math.nan,
            "idf1": 2 * idtp / (2 * idtp + idfp + idfn) if idtp + idfp + idfn else math.nan,
            "num_switches": float(sw)}


def mot_differences(runs: Sequence[LogRun], radius: float, n: int, chunk_s: float = 10.0,
                    seed: int = 0, a: str = "tracked", b: str = "tracked_gnn",
                    whole: Mapping[str, dict | None] | None = None) -> dict | None:
    """MOTA, IDF1 and ID switches of `a` minus `b` at `radius`, with a 95 % interval from `n`
    paired resamples of `chunk_s`-second pieces of the logs (the same pieces for both; each
    piece scored on its own, so a piece is a block of correlated scans). `difference` is that of
    the pieces pooled (the statistic the interval is about: identities and switches do not
    carry across pieces), `difference_whole_logs` that of the MOT table. None without object
    identities. `whole`: the whole-log summaries per mode, where already scored."""
    keys, counts = [], {a: [], b: []}
    for i, r in enumerate(runs):
        fa, fb = r.mot.get(a, []), r.mot.get(b, [])
        t0 = min((f[0].stamp for f in (fa, fb) if f), default=0.0)  # the same pieces for both
        ca, cb = mot_chunks(fa, chunk_s, t0), mot_chunks(fb, chunk_s, t0)
        for k in sorted(ca.keys() & cb.keys()):
            keys.append((i, k))
            for mode, chunk in ((a, ca[k]), (b, cb[k])):
                res = score_recording(chunk, radius)
                counts[mode].append([getattr(res, c) for c in MOT_COUNTS])
    if not keys:
        return None
    ma, mb = np.array(counts[a], dtype=np.float64), np.array(counts[b], dtype=np.float64)
    whole = whole or {m: mot_summary(runs, m, radius) for m in (a, b)}  # the MOT table's
    full_a, full_b = (whole.get(m) or {} for m in (a, b))
    rng = np.random.default_rng(seed)
    samples = [rng.integers(0, len(keys), len(keys)) for _ in range(n)]
    out = {"chunk_s": chunk_s, "chunks": len(keys), "bootstrap_samples": n}
    pieces_a, pieces_b = _mot_stats(ma.sum(0)), _mot_stats(mb.sum(0))
    for name in ("mota", "idf1", "num_switches"):
        diffs = [_mot_stats(ma[s].sum(0))[name] - _mot_stats(mb[s].sum(0))[name]
                 for s in samples]
        diffs = [d for d in diffs if math.isfinite(d)]
        va, vb = full_a.get(name), full_b.get(name)
        d = pieces_a[name] - pieces_b[name]
        out[name] = {a: va, b: vb,
                     "difference": d if math.isfinite(d) else None,
                     "difference_whole_logs": None if va is None or vb is None else va - vb,
                     "ci95": [float(x) for x in np.percentile(diffs, [2.5, 97.5])]
                     if diffs else None}
    return out


# -- paired bootstrap of AP differences -----------------------------------------------------


def _frame_rows(start: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """Row indices of `frames` (with repeats) under per-frame offsets `start`."""
    lo, hi = start[frames], start[frames + 1]
    n = hi - lo
    if n.sum() == 0:
        return np.zeros(0, np.intp)
    return np.repeat(lo - np.concatenate([[0], np.cumsum(n)[:-1]]), n) + np.arange(n.sum())


def resampled_ap(mm: ModeMatches, radius: float, frames: np.ndarray) -> float | None:
    """AP of `mm` at `radius` over the annotated frames `frames` (indices, repeats allowed)."""
    rows = _frame_rows(mm.det_start, frames)
    n_gt = int((mm.gt_start[frames + 1] - mm.gt_start[frames]).sum())
    k = mm.radii.index(radius)
    return average_precision(pr_curve(mm.scores[rows], mm.gains[k][rows], n_gt))


def block_resample(n_frames: int, block: int, rng: np.random.Generator) -> np.ndarray:
    """A moving-block bootstrap resample of `n_frames` frame indices: blocks of `block`
    consecutive frames (scans in a row are not independent: one missed person is missed on many
    of them), from uniform starts, end to end, cut to `n_frames`."""
    block = max(1, min(block, n_frames))
    starts = rng.integers(0, n_frames - block + 1, -(-n_frames // block))
    return (starts[:, None] + np.arange(block)).ravel()[:n_frames]


def bootstrap_differences(results: Mapping[str, EvaluationResult], base: str, radius: float,
                          n: int, seed: int = 0, block: int = 1,
                          names: Sequence[str] | None = None) -> dict[str, dict[str, dict]]:
    """Per other mode and class (agnostic first, or `names`): AP(mode) - AP(base) with a 95 %
    interval from `n` paired block resamples (`block_resample`) of the scored frames (the same
    frames for both sides)."""
    rng = np.random.default_rng(seed)
    n_frames = results[base].n_frames
    samples = [block_resample(n_frames, block, rng) for _ in range(n)]
    out: dict[str, dict[str, dict]] = {}
    for mode, res in results.items():
        if mode == base:
            continue
        out[mode] = {}
        for name in (names or (AGNOSTIC, *res.classes)):
            a, b = results[base].matches[name], res.matches[name]
            full_a = average_precision(a.curve(radius))
            full_b = average_precision(b.curve(radius))
            diffs = []
            for s in samples:
                ap_a, ap_b = resampled_ap(a, radius, s), resampled_ap(b, radius, s)
                if ap_a is not None and ap_b is not None:
                    diffs.append(ap_b - ap_a)
            lo, hi = (np.percentile(diffs, [2.5, 97.5]) if diffs else (np.nan, np.nan))
            out[mode][name] = {
                "ap_" + base: full_a, "ap_" + mode: full_b,
                "difference": None if full_a is None or full_b is None else full_b - full_a,
                "ci95": None if not diffs else [float(lo), float(hi)],
                "bootstrap_samples": len(diffs)}
    return out


# -- the report -----------------------------------------------------------------------------


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.3f}"


def false_positive_sources(runs: Sequence[LogRun], m: Mapping, radius: float,
                           whole_scan: bool = False) -> dict[str, dict]:
    """Per mode, where its items scored at its agnostic peak-F1 threshold lie against the
    objects (`evaluation.fp_sources`, a `near_*` column for every class the ground truth may
    hold), over every scan with full ground truth; a log's evaluation region is honoured as
    `drow-eval` does (`check_region_frame`) unless `whole_scan`."""
    regions = []  # per run, per frame: the region that applies (read once per log)
    for r in runs:
        region = None if whole_scan else read_region(r.path)
        regions.append([check_region_frame(region, fr.frame_id, f"{r.path}: {fr.label}")
                        for fr in r.frames])
    out: dict[str, dict] = {}
    for mode in MODES:
        thr = m[mode][radius_key(radius)][AGNOSTIC]["threshold_at_peak_f1"]
        if thr is None:
            continue
        triples = [(det, gt, reg) for r, regs in zip(runs, regions)
                   for det, gt, reg in zip(r.dets[mode], r.truth, regs)]
        out[mode] = fp_sources(triples, thr, radius, CLASSES).to_json()
    return out


def report_markdown(m: dict, radius: float, plots: Mapping[str, str]) -> str:
    """report.md: the three modes side by side and the AP differences with their intervals."""
    key = radius_key(radius)
    names = [AGNOSTIC, *m["classes"]]
    lines = [f"# Single-scan against tracked: {m['data']}", "",
             f"{m['n_frames']} scored scans (every scan of a log's full ground truth, else "
             f"its annotated ones) of {len(m['logs'])} log(s); model "
             f"{m['model']}; match radius {radius:g} m; region "
             f"{'applied' if m['region_applied'] else 'not applied / none'}.", "",
             "What tracking buys: `tracked` is what `drow-run` publishes (confirmed and coasting "
             "tracks, causal), scored by confidence x class belief; `tracked_gnn` the same "
             "tracker with one hypothesis.", "",
             "| class | labels | " + " | ".join(f"{mo} AP / peak-F1 / EER" for mo in MODES)
             + " |", "|---|---|" + "---|" * len(MODES)]
    for n in names:
        cells = []
        for mo in MODES:
            r = m[mo][key][n]
            cells.append(f"{_fmt(r['ap'])} / {_fmt(r['peak_f1'])} / {_fmt(r['eer'])}")
        lines.append(f"| {n} | {m['single'][key][n].get('n_gt', '-')} | " + " | ".join(cells)
                     + " |")
    lines += ["", "`labels`: labelled objects summed over the scored scans (an AP over a few "
              "dozen of them says little)."]
    reach = {mo: m[mo][key][AGNOSTIC].get("max_recall") for mo in MODES}
    if any(v is not None for v in reach.values()):
        lines += ["", "Reach (agnostic recall with every item kept: the share of the labels that "
                  "any detection or published track matches at all; AP cannot pass it): "
                  + ", ".join(f"`{mo}` {_fmt(v)}" for mo, v in reach.items()) + "."]
    lines += ["", "AP differences against `single` (95 % paired bootstrap interval, "
              f"{m['bootstrap']} resamples of blocks of {m.get('block_scans', 1)} consecutive "
              "scored scans):", "",
              "| class | tracked - single | tracked_gnn - single |", "|---|---|---|"]
    for n in names:
        cells = []
        for mo in ("tracked", "tracked_gnn"):
            cells.append(_diff(m["differences"][mo][n]))
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    if m.get("strict"):
        lines += ["", f"Unlabelled objects in view (too few returns to label: occluded, far) are "
                  f"don't care above ({m.get('dont_care', 0)} object-scans): a detection or "
                  "track on one is neither right nor wrong. Strict, they count as objects to "
                  "find (AP):", "",
                  "| class | " + " | ".join(MODES) + " |", "|---|" + "---|" * len(MODES)]
        for n in names:
            lines.append(f"| {n} | " + " | ".join(
                _fmt(m["strict"][mo]["ap"].get(n)) for mo in MODES) + " |")
    if m.get("by_kind"):
        lines += ["", "By object (agnostic AP; each kind scored with the other kinds' objects "
                  "as don't care; `just_born`: first labelled < 1 s ago, `after_gap`: labelled "
                  "again < 1 s after scans where it was not, `sparse`: < 10 returns, `standing`: "
                  "slower than 0.1 m/s; reach as above, of that kind's labels):", "",
                  "| kind | objects | single | tracked | tracked - single | tracked_gnn - "
                  "single | reach single / tracked |", "|---|---|---|---|---|---|---|"]
        for kind, k in m["by_kind"].items():
            t, g = k["tracked"][AGNOSTIC], k["tracked_gnn"][AGNOSTIC]
            mr = k.get("max_recall", {})
            lines.append(f"| {kind} | {k['n_objects']} | {_fmt(t['ap_single'])} | "
                         f"{_fmt(t['ap_tracked'])} | {_diff(t)} | {_diff(g)} | "
                         f"{_fmt(mr.get('single'))} / {_fmt(mr.get('tracked'))} |")
    if m.get("false_positive_sources"):
        lines += fp_source_lines(m["false_positive_sources"], radius)
    lines += ["", "Per log (agnostic AP):", "", "| log | scans | single | tracked | tracked_gnn "
              "| annotated scans the pipeline dropped |", "|---|---|---|---|---|---|"]
    for lg in m["logs"]:
        lines.append(f"| {lg['log']} | {lg['n_frames']} | " + " | ".join(
            _fmt(lg[mo]) for mo in MODES) + f" | {lg['missing']} |")
    rel, ex = m.get("reliability", {}), m.get("existence_reliability", {})
    if rel:
        cal = m.get("tracker_calibration")
        lines += ["", f"Calibration at {radius:g} m, expected calibration error: a detection's "
                  "score or a track's confidence is right when it matches a labelled object of "
                  "its most probable class: " + ", ".join(
                      f"`{mo}` {r['ece']:.3f}" for mo, r in rel.items())
                  + "; a track's confidence alone (existence) is right when the track matches a "
                  "labelled object of any class: " + ", ".join(
                      f"`{mo}` {r['ece']:.3f}" for mo, r in ex.items()) + ". "
                  + (f"Track confidences are calibrated (`confidence.calibration` "
                     f"{[round(v, 4) for v in cal]}, `drow-eval calibrate-tracks`)." if cal else
                     "Track confidences are not calibrated (`confidence.calibration` null).")]
    mot = m.get("mot", {})
    if any(v is not None for per in mot.values() for v in per.values()):
        cols = ("mota", "motp", "idf1", "hota", "deta", "assa", "num_switches",
                "switches_per_min", "jumps_per_min", "false_tracks_per_min", "velocity_rmse",
                "time_to_confirm_median_s")
        lines += ["", "MOT (object identities of `/ground_truth/objects`; per contiguous "
                  "segment, pooled; MOTP and velocity RMSE in m and m/s):", "",
                  "| tracker | radius | " + " | ".join(cols) + " |",
                  "|---|---|" + "---|" * len(cols)]
        for mode, per in mot.items():
            for rad, summ in per.items():
                if summ is not None:
                    lines.append(f"| {mode} | {rad} m | " + " | ".join(
                        _fmt(summ[c]) for c in cols) + " |")
    strict_mot = m.get("mot_strict", {})
    if any(v is not None for per in strict_mot.values() for v in per.values()):
        lines += ["", "MOT strict (unlabelled objects as objects to track):", "",
                  "| tracker | radius | mota | idf1 | num_switches |", "|---|---|---|---|---|"]
        for mode, per in strict_mot.items():
            for rad, summ in per.items():
                if summ is not None:
                    lines.append(f"| {mode} | {rad} m | {_fmt(summ['mota'])} | "
                                 f"{_fmt(summ['idf1'])} | {_fmt(summ['num_switches'])} |")
    diffs = {r: d for r, d in m.get("mot_differences", {}).items() if d}
    if diffs:
        some = next(iter(diffs.values()))
        lines += ["", f"MHT against one hypothesis (`tracked` - `tracked_gnn`, each of "
                  f"{some['chunks']} pieces of {some['chunk_s']:.0f} s scored on its own and "
                  f"pooled, with the 95 % interval of {some['bootstrap_samples']} paired "
                  "resamples of the pieces; in brackets after it the difference over the whole "
                  "logs, as in the MOT table):", "",
                  "| radius | MOTA | IDF1 | ID switches |", "|---|---|---|---|"]
        for rad, d in diffs.items():
            lines.append(f"| {rad} m | " + " | ".join(
                f"{_diff(d[c])} ({_fmt(d[c]['difference_whole_logs'])})"
                for c in ("mota", "idf1", "num_switches")) + " |")
    for name, path in plots.items():
        lines += ["", f"![{name}]({path})"]
    return "\n".join(lines) + "\n"


def _diff(d: Mapping) -> str:
    """A difference with its interval: '+0.043 [+0.035, +0.048]'."""
    v, ci = d.get("difference"), d.get("ci95")
    if v is None:
        return "-"
    return f"{v:+.3f}" + (f" [{ci[0]:+.3f}, {ci[1]:+.3f}]" if ci else "")


def plot_compare(results: Mapping[str, EvaluationResult], radius: float, path: Path) -> Path:
    """One panel per class (and agnostic): the three modes' PR curves."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from evaluation.plots import _draw, _label, _style_pr

    first = next(iter(results.values()))
    names = [*first.classes, AGNOSTIC]
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.6), squeeze=False)
    fig.suptitle(f"Single-scan against tracked, match radius {radius:g} m, "
                 f"{first.n_frames} annotated scans")
    colours = {"single": "#444444", "tracked": "#d62728", "tracked_gnn": "#9467bd"}
    for ax, name in zip(axes[0], names):
        for mode, res in results.items():
            c = res.curves[name][radius]
            _draw(ax, c, colours[mode], _label(c, f"{mode}: "), marks=False)
        _style_pr(ax, f"{name} (n_gt {first.curves[name][radius].n_gt})")
        if ax.lines:
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=8,
                      frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


# -- the command ----------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-eval compare",
                                description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, type=Path,
                   help="an MCAP log with annotations, or a folder of them")
    p.add_argument("--out", required=True, type=Path, help="output folder (created)")
    p.add_argument("--model", type=Path, help="detector checkpoint (default: the fusion "
                                              "config's, else the shipped model)")
    p.add_argument("--fusion-config", type=Path,
                   help="pipeline YAML (default: config/fusion.yaml)")
    p.add_argument("--config", type=Path, help="evaluation YAML (default: config/evaluation.yaml)")
    p.add_argument("--whole-scan", action="store_true",
                   help="ignore the logs' evaluation regions")
    p.add_argument("--annotated-only", action="store_true",
                   help="score only the annotated scans (the DROW protocol's 5 %%), not every "
                        "scan of a simulated log's full ground truth")
    p.add_argument("--bootstrap", type=int, default=200, metavar="N",
                   help="paired bootstrap resamples for the AP, MOTA and IDF1 differences "
                        "(default 200)")
    p.add_argument("--block-scans", type=int, default=130, metavar="B",
                   help="bootstrap blocks of B consecutive scored scans (default 130: 10 s at "
                        "13 Hz; the MOT differences resample pieces of B scan periods)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("-q", "--quiet", action="store_true")
    return p


def _logs(data: Path, command: str = "compare") -> list[Path]:
    """The MCAP logs at `data` (a log, or a folder of them) that `command` replays through the
    pipeline; EvalDataError naming `data` where there are none."""
    if data.is_dir():
        logs = mcap_folder(data)
        if not logs:
            raise EvalDataError(f"{data}: no MCAP logs in this folder ({command} replays logs "
                                f"through the pipeline: drow-sim --format mcap writes them)")
        return logs
    if not data.exists():
        raise EvalDataError(f"{data}: no such file or folder")
    if not is_mcap(data):
        raise EvalDataError(f"{data}: {command} reads MCAP logs (the pipeline replays a log's "
                            f"lasers and odometry); a DROW folder has no such log")
    return [data]


def run(args: argparse.Namespace) -> int:
    from drow_detect.detector import Detector  # lazily: loads torch
    from drow_track.config import TrackerConfig, default_config_path, load_config
    from evaluation.cli import build_frames
    from fusion.config import default_fusion_config_path, load_fusion_config

    fusion_path = args.fusion_config or default_fusion_config_path()
    check_output_folder(args.out, [args.data, args.model, args.config, args.fusion_config])
    logs = _logs(args.data)
    if args.bootstrap < 0:
        raise ValueError(f"--bootstrap must be >= 0, got {args.bootstrap}")
    if args.block_scans < 1:
        raise ValueError(f"--block-scans must be >= 1, got {args.block_scans}")
    cfg: EvaluationConfig = load_evaluation_config(args.config)
    fusion_cfg = load_fusion_config(args.fusion_config)
    model = args.model or fusion_cfg.model
    detector = Detector.load(model, precision=fusion_cfg.precision)
    tpath = fusion_cfg.tracker_config or (default_config_path()
                                          if default_config_path().is_file() else None)
    tracker_cfg = load_config(tpath) if tpath else TrackerConfig()
    t0 = time.perf_counter()
    runs = [run_log(p, fusion_cfg, detector, tracker_cfg, cfg.stamp_tolerance_s,
                    progress=not args.quiet, annotated_only=args.annotated_only,
                    whole_scan=args.whole_scan) for p in logs]
    wanted = tuple(c for c in cfg.classes if c in detector.classes)
    classes = annotated_classes([f for r in runs for f in r.frames], wanted)
    radius = cfg.headline_radius
    per_log: list[dict] = [{"log": str(r.path), "n_frames": len(r.frames), "missing": r.missing,
                            "pipeline": r.counters} for r in runs]
    region_applied = False

    def scored(mode: str, kind: str | None = None, strict: bool = False,
               rows: list[dict] | None = None) -> tuple[EvaluationResult, EvalFrames]:
        nonlocal region_applied
        parts: list[EvalFrames] = []
        for i, r in enumerate(runs):
            frames, dets = r.view(mode, radius, kind, strict)
            ef = build_frames(r.path, frames, dets, classes, args.whole_scan)
            region_applied |= ef.region is not None and ef.region.applied
            parts.append(ef)
            if rows is not None:
                rows[i][mode] = average_precision(evaluate(ef, cfg).curves[AGNOSTIC][radius])
        frames = pooled(parts)
        return evaluate(frames, cfg), frames

    per_mode: dict[str, EvaluationResult] = {}
    pooled_frames: dict[str, EvalFrames] = {}
    strict: dict[str, EvaluationResult] = {}
    for mode in MODES:
        per_mode[mode], pooled_frames[mode] = scored(mode, rows=per_log)
        strict[mode] = scored(mode, strict=True)[0]
    has_truth = any(g is not None for r in runs for g in r.truth)
    by_kind: dict[str, dict] = {}
    for kind in (KINDS if has_truth else ()):
        res = {mode: scored(mode, kind)[0] for mode in MODES}
        n_gt = res["single"].curves[AGNOSTIC][radius].n_gt
        by_kind[kind] = {"n_objects": n_gt, "max_recall": {
            mode: max_recall(r.curves[AGNOSTIC][radius]) for mode, r in res.items()},
            **bootstrap_differences(res, "single", radius, args.bootstrap,
                                    block=args.block_scans, names=(AGNOSTIC,))}
    source = str(model) if model else "default model"
    mot = {mode: {f"{r:g}": mot_summary(runs, mode, r) for r in MOT_RADII} for mode in MOT_MODES}
    m: dict = {mode: metrics(res, str(args.data), source) for mode, res in per_mode.items()}
    m.update(data=str(args.data), model=source, classes=list(classes),
             n_frames=per_mode["single"].n_frames, headline_radius=radius,
             region_applied=region_applied, bootstrap=args.bootstrap,
             block_scans=args.block_scans, logs=per_log,
             fusion_config=str(fusion_path), detector_precision=detector.precision,
             tracker=tracker_cfg.model_dump(mode="json"),
             dont_care=sum(len(g.unlabelled) for r in runs for g in r.truth if g is not None),
             differences=bootstrap_differences(per_mode, "single", radius, args.bootstrap,
                                               block=args.block_scans),
             strict={mode: {"ap": {n: average_precision(res.curves[n][radius])
                                   for n in (AGNOSTIC, *res.classes)}}
                     for mode, res in strict.items()},
             by_kind=by_kind,
             mot=mot,
             mot_strict={mode: {f"{r:g}": mot_summary(runs, mode, r, strict=True)
                                for r in MOT_RADII} for mode in MOT_MODES},
             mot_differences={f"{r:g}": mot_differences(
                 runs, r, args.bootstrap, args.block_scans * scan_period(runs),
                 whole={mode: mot[mode][f"{r:g}"] for mode in MOT_MODES}) for r in MOT_RADII},
             reliability={mode: reliability(f, radius) for mode, f in pooled_frames.items()},
             existence_reliability={mode: reliability(pooled_frames[mode], radius, agnostic=True)
                                    for mode in MOT_MODES},
             tracker_calibration=(list(tracker_cfg.confidence.calibration)
                                  if tracker_cfg.confidence.calibration else None))
    if has_truth:
        m["false_positive_sources"] = false_positive_sources(runs, m, radius, args.whole_scan)
    args.out.mkdir(parents=True, exist_ok=True)
    plots = {}
    if not args.no_plots:
        plots["PR curves"] = plot_compare(per_mode, cfg.headline_radius,
                                          args.out / "pr_compare.png").name
        plots["Reliability of the scores and track confidences"] = plot_reliability(
            args.out / "reliability.png", {
                "single (own class)": m["reliability"]["single"],
                **{f"{mo} (existence)": r for mo, r in m["existence_reliability"].items()}},
            ylabel="share right (own class; existence: any class)").name
    (args.out / "metrics.json").write_text(json.dumps(m, indent=2, allow_nan=False) + "\n")
    (args.out / "report.md").write_text(report_markdown(m, cfg.headline_radius, plots))
    if not args.quiet:
        d = m["differences"]["tracked"][AGNOSTIC]
        print(f"drow-eval compare: {m['n_frames']} scored scans of {len(logs)} log(s) in "
              f"{time.perf_counter() - t0:.1f} s; agnostic AP single {_fmt(d['ap_single'])}, "
              f"tracked {_fmt(d['ap_tracked'])}, tracked_gnn "
              f"{_fmt(m['differences']['tracked_gnn'][AGNOSTIC]['ap_tracked_gnn'])}; wrote "
              f"{args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    return report_errors("drow-eval compare", lambda: run(args), args.out)


if __name__ == "__main__":
    sys.exit(main())
