"""Multi-object tracking metrics for any recording: CLEAR MOT and IDF1 (`motmetrics`), HOTA
(`trackeval`), plus velocity error, time to confirm and false confirmed tracks.

Input is a sequence of `MotFrame`s: per scan, the ground-truth objects and the reported tracks in
one frame, fixed or (a laser on a moving robot) with that frame's pose in a fixed one
(`MotFrame.pose`). An evaluation region is the caller's job: pass only the objects and tracks that
count. A track may match an object at Euclidean distance <= `max_dist` (m).

Decisions, in one place:

- Which tracks are scored: by default only confirmed ones (what a planner consumes);
  ``confirmed_only=False`` scores every track passed.
- "Don't care" objects (exist but are not labelled, e.g. too few returns) are removed before
  scoring, together with the tracks they absorb. Per frame one assignment (tracks x all objects)
  takes, in this order, the most matches to labelled objects, then the most matches to don't-care
  objects, then the least total distance; the tracks it gives to don't-care objects are dropped
  from that frame. So a don't-care object only absorbs what would otherwise be a false positive,
  never takes a track a labelled object could have had, and is never a miss. The metrics'
  own matching (continuity-aware in `motmetrics`, per-frame in `trackeval`) then runs on what is
  left. ``strict=True`` scores don't-care objects as normal objects; report both.
- Matching ignores classes (class-agnostic MOT); `class_accuracy` says how often the matched
  pairs agree.
- HOTA: `trackeval`'s HOTA on 2D-distance similarities ``sim = max(0, 1 - d / max_dist)``, so its
  19 thresholds alpha = 0.05 ... 0.95 are the distance radii ``(1 - alpha) * max_dist``; HOTA,
  DetA, AssA are the means over alpha, as TrackEval reports them.
- A false confirmed track: a confirmed track id that over all its scored frames never matched an
  object (neither a CLEAR MOT match nor absorption by a don't-care object). Per minute of
  ``duration_s`` = last stamp - first stamp.
- Time to confirm, per labelled object: from its first labelled frame to the first frame where a
  confirmed track matches it (CLEAR MOT matching); ``inf`` if that never happens.
- Velocity RMSE: sqrt of the mean squared norm of (track velocity - true velocity) over matched
  pairs where both velocities are finite.
- Track jumps: a track passed (confirmed ones only, with ``confirmed_only``) present in two
  consecutive frames whose position in the later one, in the fixed frame, lies more than
  `max_dist` from where the earlier position and velocity (0 where unknown) put it: it took
  another object's detections, or a multi-hypothesis tracker revised which detections it took. No
  ground truth is read, so tracks a don't-care object absorbs count too and ``strict`` changes
  nothing; a jump into or out of an evaluation region the caller applied is not seen. A planner
  sees such a track teleport. Per minute of ``duration_s``.
- Segments: real recordings have long gaps of dropped scans; `split_segments` cuts them, each
  segment is scored on its own, and `pool` adds the counts (pooled MOTA = 1 - sum(FN + FP + IDSW)
  / sum(GT), pooled IDF1 from summed IDTP/IDFP/IDFN, pooled HOTA by `trackeval`'s
  `combine_sequences`), never a mean of per-segment ratios. An object seen in two segments counts
  as two objects (mostly tracked etc., time to confirm).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields

import numpy as np
from scipy.optimize import linear_sum_assignment

from drow_detect.poses import transform_points
from drow_track.types import Track, TrackStatus

from .matching import distances, within
from .scenarios import Scenario

METRICS = ("mota", "motp", "num_switches", "num_fragmentations", "idf1")
"""What `mot_metrics` returns for the synthetic scenarios."""

_MM_COUNTS = (
    "num_objects", "num_predictions", "num_matches", "num_misses", "num_false_positives",
    "num_switches", "num_fragmentations", "num_unique_objects", "mostly_tracked",
    "partially_tracked", "mostly_lost", "idtp", "idfp", "idfn",
)


@dataclass(frozen=True)
class TruthObject:
    """A ground-truth object in one frame; velocity NaN where unknown, `cls` None where unknown.
    `dont_care`: the object exists but is not labelled (see the module docstring)."""

    id: int
    x: float
    y: float
    vx: float = math.nan
    vy: float = math.nan
    cls: str | None = None
    dont_care: bool = False


@dataclass(frozen=True)
class ReportedTrack:
    """A track as scored here: a plain record in the frame of the truth (unlike
    `drow_track.types.Track`, no covariance or lifecycle beyond `confirmed`)."""

    id: int
    x: float
    y: float
    vx: float = math.nan
    vy: float = math.nan
    cls: str | None = None
    confirmed: bool = True


@dataclass(frozen=True)
class MotFrame:
    """One scan: its stamp (s), the truth objects and the reported tracks (unique ids each)."""

    stamp: float
    objects: tuple[TruthObject, ...] = ()
    tracks: tuple[ReportedTrack, ...] = ()
    pose: tuple[float, float, float] | None = None
    """(x, y, yaw) of the frame the objects and tracks are given in, in a fixed frame, where
    that frame moves (a laser on a moving robot); None: they are in the fixed frame. Only the
    track jumps read it: matching is per frame."""


@dataclass(frozen=True)
class MotResult:
    """Counts of one scored sequence (or of several, pooled); the metrics are properties of them.

    Counts are object-frames / track-frames as in `motmetrics`: `num_objects` (GT), `num_matches`
    (matched, not switched), `num_switches` (IDSW), `num_misses` (FN), `num_false_positives` (FP).
    """

    frames: int
    duration_s: float
    num_objects: int
    num_predictions: int
    num_matches: int
    num_misses: int
    num_false_positives: int
    num_switches: int
    num_fragmentations: int
    num_unique_objects: int
    mostly_tracked: int
    partially_tracked: int
    mostly_lost: int
    idtp: int
    idfp: int
    idfn: int
    match_dist_sum: float
    """Sum of the matched distances (m), MATCH and SWITCH events."""
    velocity_sq_err_sum: float
    velocity_pairs: int
    class_agree: int
    class_pairs: int
    confirmed_tracks: int
    false_tracks: int
    absorbed: int
    """Track-frames dropped because a don't-care object took them."""
    track_jumps: int
    """Consecutive-frame moves of a scored track more than `max_dist` past its prediction."""
    confirm_delays_s: tuple[tuple[int, float], ...]
    """(object id, seconds from first labelled frame to first confirmed match; inf: never)."""
    hota_raw: Mapping[str, np.ndarray] = field(repr=False, compare=False, default_factory=dict)
    """`trackeval` HOTA per-alpha results, kept for pooling."""

    @property
    def mota(self) -> float:
        """1 - (FN + FP + IDSW) / GT."""
        return 1.0 - _div(self.num_misses + self.num_false_positives + self.num_switches,
                          self.num_objects)

    @property
    def motp(self) -> float:
        """Mean distance (m) of the matched pairs."""
        return _div(self.match_dist_sum, self.num_matches + self.num_switches)

    @property
    def idf1(self) -> float:
        """2 IDTP / (2 IDTP + IDFP + IDFN)."""
        return _div(2 * self.idtp, 2 * self.idtp + self.idfp + self.idfn)

    @property
    def idp(self) -> float:
        """IDTP / (IDTP + IDFP)."""
        return _div(self.idtp, self.idtp + self.idfp)

    @property
    def idr(self) -> float:
        """IDTP / (IDTP + IDFN)."""
        return _div(self.idtp, self.idtp + self.idfn)

    @property
    def hota(self) -> float:
        """HOTA, mean over trackeval's alpha thresholds."""
        return _mean(self.hota_raw, "HOTA")

    @property
    def deta(self) -> float:
        """Detection accuracy of HOTA, mean over alpha."""
        return _mean(self.hota_raw, "DetA")

    @property
    def assa(self) -> float:
        """Association accuracy of HOTA, mean over alpha."""
        return _mean(self.hota_raw, "AssA")

    @property
    def velocity_rmse(self) -> float:
        """RMS of the velocity error norm (m/s) over matched pairs with known velocities."""
        return math.sqrt(_div(self.velocity_sq_err_sum, self.velocity_pairs))

    @property
    def class_accuracy(self) -> float:
        """Fraction of matched pairs (both classes known) whose classes agree."""
        return _div(self.class_agree, self.class_pairs)

    @property
    def time_to_confirm_median_s(self) -> float:
        """Median over labelled objects of the time to confirm (inf counts as never)."""
        d = [s for _, s in self.confirm_delays_s]
        return float(np.median(d)) if d else math.nan

    @property
    def false_tracks_per_min(self) -> float:
        """False confirmed tracks per minute."""
        return _div(self.false_tracks, self.duration_s / 60.0)

    @property
    def switches_per_min(self) -> float:
        """ID switches per minute."""
        return _div(self.num_switches, self.duration_s / 60.0)

    @property
    def jumps_per_min(self) -> float:
        """Track jumps per minute."""
        return _div(self.track_jumps, self.duration_s / 60.0)

    def summary(self) -> dict[str, float]:
        """The headline numbers, for reports."""
        names = ("mota", "motp", "num_objects", "num_misses", "num_false_positives",
                 "num_switches", "num_fragmentations", "mostly_tracked",
                 "partially_tracked", "mostly_lost", "idf1", "idp", "idr", "hota", "deta",
                 "assa", "velocity_rmse", "class_accuracy", "time_to_confirm_median_s",
                 "false_tracks", "false_tracks_per_min", "switches_per_min", "track_jumps",
                 "jumps_per_min")
        return {n: float(getattr(self, n)) for n in names}


def score_tracks(
    frames: Sequence[MotFrame], max_dist: float, *, strict: bool = False,
    confirmed_only: bool = True,
) -> MotResult:
    """Score one contiguous sequence of frames (stamps non-decreasing) at radius `max_dist` (m).

    `strict`: don't-care objects count as normal objects. `confirmed_only`: score only confirmed
    tracks. See the module docstring for every definition.
    """
    import motmetrics as mm  # heavy (pandas); only needed here

    stamps = [f.stamp for f in frames]
    if any(b < a for a, b in zip(stamps, stamps[1:])):
        raise ValueError("MOT frames must be in stamp order")
    acc = mm.MOTAccumulator(auto_id=False)
    kept: list[tuple[list[TruthObject], list[ReportedTrack]]] = []
    absorbed_ids: set[int] = set()
    confirmed_ids: set[int] = set()
    n_absorbed = 0
    for k, f in enumerate(frames):
        objs, trks, gone = _prepare(f, max_dist, strict, confirmed_only)
        d = distances(_xy(objs), _xy(trks))
        d[~within(d, max_dist)] = np.nan
        acc.update([o.id for o in objs], [t.id for t in trks], d, frameid=k)
        kept.append((objs, trks))
        absorbed_ids |= {t.id for t in gone}
        n_absorbed += len(gone)
        confirmed_ids |= {t.id for t in (*trks, *gone) if t.confirmed}
    c = mm.metrics.create().compute(acc, metrics=list(_MM_COUNTS), name="seq").iloc[0]
    ev = acc.mot_events
    ev = ev[ev["Type"].isin(["MATCH", "SWITCH"])]  # the matched pairs (a SWITCH is one too)
    pairs: dict[int, list[tuple[int, int]]] = {}
    for (k, _), oid, hid in zip(ev.index, ev["OId"], ev["HId"]):
        pairs.setdefault(int(k), []).append((int(oid), int(hid)))
    extras = _pair_stats(frames, kept, pairs, absorbed_ids, confirmed_ids)
    return MotResult(
        frames=len(frames), duration_s=float(stamps[-1] - stamps[0]) if stamps else 0.0,
        **{n: int(c[n]) for n in _MM_COUNTS}, match_dist_sum=float(np.nansum(ev["D"])),
        absorbed=n_absorbed, track_jumps=track_jumps(frames, max_dist, confirmed_only),
        hota_raw=_hota(kept, max_dist), **extras,
    )


def track_jumps(frames: Sequence[MotFrame], max_dist: float, confirmed_only: bool = True) -> int:
    """How often a track, in two consecutive frames, lands more than `max_dist` from where its
    earlier position and velocity (0 where unknown) put it (see the module docstring)."""
    n, prev, prev_stamp = 0, {}, None
    for f in frames:
        kept = [t for t in f.tracks if t.confirmed or not confirmed_only]
        xy, v = _xy(kept), np.nan_to_num(np.array([[t.vx, t.vy] for t in kept]).reshape(-1, 2))
        if f.pose is not None:  # into the fixed frame: positions moved, velocities turned
            xy, v = transform_points(f.pose, xy), transform_points((0.0, 0.0, f.pose[2]), v)
        cur = {t.id: (p, w) for t, p, w in zip(kept, xy, v)}
        if prev_stamp is not None:
            dt = f.stamp - prev_stamp
            for i, (p, _) in cur.items():
                if i in prev:
                    q, w = prev[i]
                    n += float(np.hypot(*(p - q - w * dt))) > max_dist
        prev, prev_stamp = cur, f.stamp
    return n


def pool(results: Sequence[MotResult]) -> MotResult:
    """Results of several segments as one: counts summed, HOTA by `trackeval`'s pooling."""
    from trackeval.metrics import HOTA

    if not results:
        raise ValueError("nothing to pool")
    sums = {f.name: sum(getattr(r, f.name) for r in results) for f in fields(MotResult)
            if f.name not in ("confirm_delays_s", "hota_raw")}
    raw = [r.hota_raw for r in results if r.hota_raw]
    return MotResult(
        **sums, confirm_delays_s=tuple(p for r in results for p in r.confirm_delays_s),
        hota_raw=HOTA().combine_sequences(dict(enumerate(raw))) if raw else {},
    )


def split_segments(stamps: Sequence[float] | np.ndarray, max_gap_s: float = 1.0) -> list[slice]:
    """Index ranges of the contiguous parts of sorted `stamps`: a new one starts after a gap
    above `max_gap_s`, so that dropped stretches of scans are not scored as tracking failures."""
    t = np.asarray(stamps, dtype=np.float64)
    if t.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(t) > max_gap_s) + 1
    bounds = [0, *cuts.tolist(), t.size]
    return [slice(a, b) for a, b in zip(bounds, bounds[1:])]


def score_recording(
    frames: Sequence[MotFrame], max_dist: float, max_gap_s: float = 1.0, *,
    strict: bool = False, confirmed_only: bool = True,
) -> MotResult:
    """`score_tracks` per segment (`split_segments`), pooled: a recording with dropped scans."""
    frames = list(frames)
    segs = split_segments([f.stamp for f in frames], max_gap_s) or [slice(0, 0)]
    return pool([score_tracks(frames[s], max_dist, strict=strict, confirmed_only=confirmed_only)
                 for s in segs])


def reported_tracks(tracks: Sequence[Track]) -> tuple[ReportedTrack, ...]:
    """The tracker's output as scored records; confirmed = confirmed or coasting."""
    live = (TrackStatus.CONFIRMED, TrackStatus.COASTING)
    return tuple(ReportedTrack(t.id, float(t.state[0]), float(t.state[1]), float(t.state[2]),
                               float(t.state[3]), t.class_name if t.class_probs else None,
                               t.status in live) for t in tracks)


def scenario_frames(scenario: Scenario, frames: Sequence[Sequence[Track]]) -> list[MotFrame]:
    """A synthetic scenario's truth (velocities by finite differences) beside per-scan tracks."""
    if len(frames) != len(scenario.stamps):
        raise ValueError(f"{len(frames)} track frames for {len(scenario.stamps)} scans")
    pos = scenario.truth
    vel = (np.gradient(pos, scenario.stamps, axis=1) if len(scenario.stamps) > 1
           else np.full_like(pos, np.nan))
    out = []
    for k, tracks in enumerate(frames):
        objs = tuple(TruthObject(i, *map(float, pos[i, k]), *map(float, vel[i, k]),
                                 scenario.classes[i])
                     for i in range(len(pos)) if np.isfinite(pos[i, k]).all())
        out.append(MotFrame(float(scenario.stamps[k]), objs, reported_tracks(tracks)))
    return out


def mot_metrics(
    scenario: Scenario, frames: Sequence[Sequence[Track]], max_dist: float = 0.5
) -> dict[str, float]:
    """METRICS of per-scan tracks (all of them, tentative included) against a scenario's truth."""
    r = score_tracks(scenario_frames(scenario, frames), max_dist, confirmed_only=False)
    return {m: float(getattr(r, m)) for m in METRICS}


def _prepare(
    frame: MotFrame, max_dist: float, strict: bool, confirmed_only: bool
) -> tuple[list[TruthObject], list[ReportedTrack], list[ReportedTrack]]:
    """(objects scored, tracks scored, tracks absorbed by don't-care objects) of one frame."""
    for kind, items in (("object", frame.objects), ("track", frame.tracks)):
        if len({i.id for i in items}) != len(items):
            raise ValueError(f"duplicate {kind} id in the frame at {frame.stamp}")
    trks = [t for t in frame.tracks if t.confirmed or not confirmed_only]
    if strict:
        return list(frame.objects), trks, []
    labelled = [o for o in frame.objects if not o.dont_care]
    ignored = [o for o in frame.objects if o.dont_care]
    if not ignored or not trks:
        return labelled, trks, []
    gone = set(absorbed(_xy(trks), _xy(labelled), _xy(ignored), max_dist).tolist())
    return (labelled, [t for i, t in enumerate(trks) if i not in gone],
            [t for i, t in enumerate(trks) if i in gone])


def absorbed(trk: np.ndarray, lab: np.ndarray, ign: np.ndarray, r: float) -> np.ndarray:
    """Indices of the points `trk` (tracks or detections, (n, 2)) that the don't-care objects
    `ign` take in the lexicographic optimum of one assignment to labelled objects `lab` and
    `ign` within `r`: most labelled matches, then most don't-care matches, then least distance
    (the one rule of MOT and of `drow-eval compare`'s precision/recall)."""
    d = distances(trk, np.vstack([lab, ign]))
    ok = within(d, r)
    w_ign = (r + 1.0) * (len(trk) + 1)  # above any sum of distances
    w_lab = w_ign * (len(trk) + 1)  # above any number of don't-care matches
    bonus = np.where(np.arange(d.shape[1]) < len(lab), w_lab, w_ign)
    cost = np.where(ok, d - bonus[None, :], 0.0)
    rows, cols = linear_sum_assignment(cost)
    keep = ok[rows, cols] & (cols >= len(lab))
    return rows[keep]


def _pair_stats(
    frames: Sequence[MotFrame], kept: list[tuple[list[TruthObject], list[ReportedTrack]]],
    pairs: dict[int, list[tuple[int, int]]], absorbed_ids: set[int], confirmed_ids: set[int],
) -> dict:
    """Velocity error, class agreement, time to confirm and false tracks from the matches."""
    sq, n_v, agree, n_c = 0.0, 0, 0, 0
    first_seen: dict[int, float] = {}
    confirmed_at: dict[int, float] = {}
    matched_ids = set(absorbed_ids)
    for k, (objs, trks) in enumerate(kept):
        by_o = {o.id: o for o in objs}
        by_t = {t.id: t for t in trks}
        for o in objs:
            first_seen.setdefault(o.id, frames[k].stamp)
        for oid, hid in pairs.get(k, []):
            o, t = by_o[oid], by_t[hid]
            matched_ids.add(hid)
            if t.confirmed:
                confirmed_at.setdefault(oid, frames[k].stamp)
            dv = np.array([t.vx - o.vx, t.vy - o.vy])
            if np.isfinite(dv).all():
                sq += float(dv @ dv)
                n_v += 1
            if o.cls is not None and t.cls is not None:
                agree += o.cls == t.cls
                n_c += 1
    delays = tuple((oid, confirmed_at.get(oid, math.inf) - t0) for oid, t0 in first_seen.items())
    return dict(velocity_sq_err_sum=sq, velocity_pairs=n_v, class_agree=agree, class_pairs=n_c,
                confirmed_tracks=len(confirmed_ids), false_tracks=len(confirmed_ids - matched_ids),
                confirm_delays_s=delays)


def _hota(kept: list[tuple[list[TruthObject], list[ReportedTrack]]], max_dist: float) -> dict:
    """`trackeval` HOTA of the scored frames, similarity max(0, 1 - d / max_dist)."""
    from trackeval.metrics import HOTA

    gt_index: dict[int, int] = {}
    tr_index: dict[int, int] = {}
    gt_ids, tr_ids, sims = [], [], []
    for objs, trks in kept:
        gt_ids.append(np.array([gt_index.setdefault(o.id, len(gt_index)) for o in objs], int))
        tr_ids.append(np.array([tr_index.setdefault(t.id, len(tr_index)) for t in trks], int))
        sims.append(np.clip(1.0 - distances(_xy(objs), _xy(trks)) / max_dist, 0.0, None))
    data = dict(num_gt_ids=len(gt_index), num_tracker_ids=len(tr_index),
                num_gt_dets=sum(map(len, gt_ids)), num_tracker_dets=sum(map(len, tr_ids)),
                gt_ids=gt_ids, tracker_ids=tr_ids, similarity_scores=sims)
    return HOTA().eval_sequence(data)


def _xy(items: Sequence[TruthObject] | Sequence[ReportedTrack]) -> np.ndarray:
    return np.array([(i.x, i.y) for i in items], dtype=np.float64).reshape(-1, 2)


def _div(a: float, b: float) -> float:
    return a / b if b else math.nan


def _mean(raw: Mapping[str, np.ndarray], key: str) -> float:
    return float(np.mean(raw[key])) if key in raw else math.nan


__all__ = ["METRICS", "MotFrame", "MotResult", "ReportedTrack", "TruthObject", "mot_metrics",
           "pool", "reported_tracks", "scenario_frames", "score_recording", "score_tracks",
           "split_segments", "track_jumps"]
