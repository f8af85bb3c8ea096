"""Estimate one laser's mount relative to another from their scans of the same static structure.

Method (`estimate_mount`), in the reference laser's frame:

1. Pairs (`pair_scans`): each scan of the laser goes with the reference scan nearest in stamp
   (the lasers are not synchronised). With odometry, the reference points are moved to where the
   reference laser was at the laser's stamp (the base motion between the two stamps, taken into
   the reference laser's frame with its given mount); pairs whose base moved or turned more than
   a limit between the stamps are dropped all the same, because the motion *during* a sweep
   (about 80 ms) is not compensated and odometry stamps jitter. Without odometry the robot is
   taken to stand still. Pairs are taken evenly over the log, so a moving robot contributes many
   scenes.
2. Coarse search, global in yaw and over translations within `search_radius_m` of the guess: the
   laser's points, rotated, are correlated (FFT) with a likelihood field of the reference points
   on a few pairs; the best distinct yaws are the candidate basins.
3. Refinement: robust point-to-line ICP (Gauss-Newton, Huber weights, a correspondence gate that
   shrinks to the inlier distance), pooled over pairs. Each candidate is refined on the coarse
   pairs and scored by inliers less free-space conflicts (laser points where the reference saw
   through); the winner is refined on all pairs.
4. Quality: RMS of the inliers' point-to-line distances, inlier fraction, conflict fraction, and
   the spread (std) of per-pair refinements; too little overlap, a contradiction of the
   reference's free space, a degenerate constraint (one straight wall) or no convergence is a
   `MountEstimateError`, never a number.

Poses are planar (x, y, yaw): metres and radians, REP-103.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy import fft
from scipy.ndimage import distance_transform_edt

from drow_detect.data.mcap_io import ODOMETRY, McapLog
from drow_detect.data.odometry import OdometryError, OdometryTrack
from drow_detect.poses import IDENTITY, Pose, compose, relative, transform_points, wrap_angle
from drow_detect.scan import Scan
from fusion.icp import Fit, IcpParams, Matchable, constraint, icp, matches, points_in_range


class MountEstimateError(ValueError):
    """The mount cannot be estimated from these scans; the message says why."""


class Progress(Protocol):
    """What the functions here report progress to (a `tqdm` bar fits)."""

    def update(self, n: int = 1) -> object: ...


@dataclass(frozen=True)
class MatchParams:
    """The knobs of pairing and matching (defaults suit 2D safety scanners indoors)."""

    max_pair_dt_s: float = 0.1
    """A laser scan pairs with a reference scan at most this far apart in stamp."""
    max_motion_m: float = 0.05
    """With odometry: pairs whose base moved more than this between the two stamps are dropped."""
    max_turn_deg: float = 2.0
    """... or turned more than this."""
    min_range_m: float = 0.1
    max_range_m: float = 20.0
    """Returns outside [min_range_m, max_range_m] are not matched (far points are sparse)."""
    min_points: int = 30
    """A scan with fewer returns in range is not paired."""
    search_radius_m: float = 3.0
    """The coarse search covers translations this far from the guess's (yaw: all of 360 deg)."""
    yaw_step_deg: float = 2.0
    coarse_cell_m: float = 0.15
    coarse_sigma_m: float = 0.25
    coarse_range_m: float = 10.0
    coarse_pairs: int = 3
    """Pairs the coarse search and the candidates' refinement use."""
    candidates: int = 6
    """Distinct yaw basins (at least 10 deg apart) refined from the coarse search."""
    icp: IcpParams = IcpParams()
    """The ICP's stages (`gates_m`: its last is the inlier distance), robust loss and
    convergence; the last stage not converging is an error."""
    min_inlier_fraction: float = 0.1
    min_inliers_per_pair: int = 30
    max_conflict_fraction: float = 0.06
    """More of the laser's points (in range) than this in the reference's free space is a wrong
    match. A right one has some too: people moving, thin things the other laser's beams miss or
    that stand at another height (the three-laser room: 3 %); wrong ones place whole surfaces
    there (a disjoint synthetic view: 13 %)."""
    min_constraint: float = 0.02
    """The smallest eigenvalue of the mean normal outer product: below it the overlap fixes the
    translation in one direction only (a single straight wall)."""


@dataclass(frozen=True, eq=False)
class ScanPair:
    """A reference scan and a laser scan close in stamp, with the reference laser's motion.

    `motion` is the pose of the reference laser at the reference's stamp in the reference laser's
    frame at the laser's stamp (identity when the robot stands still)."""

    reference: Scan
    laser: Scan
    motion: Pose = IDENTITY

    @property
    def dt(self) -> float:
        """Reference stamp minus laser stamp (s)."""
        return self.reference.stamp - self.laser.stamp


@dataclass(frozen=True)
class PairSelection:
    """The pairs chosen for matching and what was left out."""

    pairs: tuple[ScanPair, ...]
    candidates: int
    """Pairs that met the limits (the chosen ones are spread evenly over them)."""
    dropped: dict[str, int] = field(default_factory=dict)
    """Reason -> number of laser scans without a usable pair."""


@dataclass(frozen=True)
class MountEstimate:
    """The laser's mount and how well the scans support it."""

    relative: Pose
    """The laser in the reference laser's frame."""
    mount: Pose
    """The laser in the base frame: `reference_mount` composed with `relative`."""
    reference_mount: Pose
    rms_m: float
    """RMS of the inliers' point-to-line distances."""
    inlier_fraction: float
    """Laser points (in range) within the inlier distance of a reference surface."""
    n_inliers: int
    n_points: int
    conflict_fraction: float
    """Laser points (in range) where the reference saw through: in its free space."""
    pairs_used: int
    spread: Pose
    """Standard deviation over pairs of per-pair refinements (x m, y m, yaw rad); NaN for one."""
    runner_up: float
    """Score of the best other yaw basin over the winner's (near 1: ambiguous; 0: none)."""


@dataclass(frozen=True)
class LogScans:
    """The two lasers' scans of a log and its odometry (None: none in the log)."""

    reference: list[Scan]
    laser: list[Scan]
    odometry: OdometryTrack | None
    odometry_source: str


# -- geometry --------------------------------------------------------------------------------

def _in_range(scan: Scan, params: MatchParams) -> np.ndarray:
    """The scan's points (N, 2) with a return inside the matching range window."""
    return points_in_range(scan, params.min_range_m, params.max_range_m)


@dataclass(eq=False)
class _Prepared(Matchable):
    """One pair ready for matching: reference points in the frame of the reference laser at
    the laser's stamp, their normals and KD-tree, the laser's points in its own frame."""

    pair: ScanPair

    @classmethod
    def of(cls, pair: ScanPair, params: MatchParams) -> "_Prepared":
        ref = transform_points(pair.motion, _in_range(pair.reference, params))
        laser = _in_range(pair.laser, params)
        if min(len(ref), len(laser)) < params.min_points:
            raise MountEstimateError(
                f"a pair has {len(ref)} reference and {len(laser)} laser returns in range; "
                f"need {params.min_points} each")
        return cls.build(ref, laser, abs(pair.reference.angle_increment), pair=pair)


# -- pairing ---------------------------------------------------------------------------------

def pair_scans(reference: Sequence[Scan], laser: Sequence[Scan],
               odometry: OdometryTrack | None = None, reference_mount: Pose = IDENTITY,
               n_pairs: int = 60, params: MatchParams = MatchParams()) -> PairSelection:
    """Pair each laser scan with the reference scan nearest in stamp, compensate the base
    motion between the stamps with `odometry` (None: the robot stood still), drop pairs too far
    apart in time or taken while moving fast, and keep `n_pairs` spread evenly over the log."""
    if n_pairs < 1:
        raise ValueError(f"n_pairs must be at least 1, got {n_pairs}")
    if not reference or not laser:
        raise MountEstimateError(f"no scans to pair: {len(reference)} reference scans, "
                                 f"{len(laser)} laser scans")
    ref_stamps = np.array([s.stamp for s in reference])
    order = np.argsort(ref_stamps, kind="stable")
    ref_sorted = ref_stamps[order]
    dropped: dict[str, int] = {}

    def drop(why: str) -> None:
        dropped[why] = dropped.get(why, 0) + 1

    kept: list[ScanPair] = []
    for scan in laser:
        k = int(np.searchsorted(ref_sorted, scan.stamp))
        near = [i for i in (k - 1, k) if 0 <= i < len(ref_sorted)]
        i = min(near, key=lambda i: abs(ref_sorted[i] - scan.stamp))
        ref = reference[int(order[i])]
        if abs(ref.stamp - scan.stamp) > params.max_pair_dt_s:
            drop(f"no reference scan within {params.max_pair_dt_s:g} s")
            continue
        if min(len(_in_range(ref, params)), len(_in_range(scan, params))) < params.min_points:
            drop(f"fewer than {params.min_points} returns in range")
            continue
        motion = IDENTITY
        if odometry is not None:
            try:
                base = relative(odometry.at(scan.stamp), odometry.at(ref.stamp))
            except OdometryError:
                drop("no odometry at the stamps")
                continue
            if (math.hypot(base[0], base[1]) > params.max_motion_m
                    or abs(math.degrees(wrap_angle(base[2]))) > params.max_turn_deg):
                drop(f"the robot moved more than {params.max_motion_m:g} m or "
                     f"{params.max_turn_deg:g} deg between the stamps")
                continue
            motion = relative(reference_mount, compose(base, reference_mount))
        kept.append(ScanPair(ref, scan, motion))
    if not kept:
        raise MountEstimateError(
            f"no usable pair of scans among {len(laser)} laser scans: "
            + "; ".join(f"{n} {why}" for why, n in sorted(dropped.items())))
    pick = np.unique(np.round(np.linspace(0, len(kept) - 1, min(n_pairs, len(kept))))
                     .astype(int))
    return PairSelection(tuple(kept[i] for i in pick), len(kept), dropped)


# -- coarse search ---------------------------------------------------------------------------

def _coarse_candidates(preps: Sequence[_Prepared], guess: Pose, params: MatchParams
                       ) -> list[tuple[float, Pose]]:
    """(score, pose) of the best distinct yaw basins: correlation of the rotated laser points'
    histogram with the reference's likelihood field, over a translation window, by FFT."""
    cell, rc, rs = params.coarse_cell_m, params.coarse_range_m, params.search_radius_m
    n_h = int(math.ceil(2 * rc / cell))
    n_l = n_h + 2 * int(math.ceil(rs / cell))
    n_t = n_l - n_h + 1
    half_l = n_l * cell / 2.0
    shape = (fft.next_fast_len(n_l, real=True),) * 2  # k + u < n_l: no wrap-around
    yaws = np.arange(0.0, 2 * math.pi, math.radians(params.yaw_step_deg))
    score = np.zeros((len(yaws), n_t, n_t))
    t0 = np.array(guess[:2])
    for prep in preps:
        ref = prep.ref - t0
        ref = ref[np.all(np.abs(ref) < half_l, axis=1)]
        occupied = np.zeros((n_l, n_l), dtype=bool)
        ij = np.clip(np.floor((ref + half_l) / cell).astype(int), 0, n_l - 1)
        occupied[ij[:, 0], ij[:, 1]] = True
        dist = distance_transform_edt(~occupied) * cell
        field_f = fft.rfft2(np.exp(-0.5 * (dist / params.coarse_sigma_m) ** 2), s=shape,
                             workers=-1)
        pts = prep.laser[np.hypot(prep.laser[:, 0], prep.laser[:, 1]) < rc * 0.999]
        for start in range(0, len(yaws), 30):
            chunk = yaws[start:start + 30]
            hist = np.zeros((len(chunk), n_h, n_h))
            for k, yaw in enumerate(chunk):
                u = transform_points((0.0, 0.0, yaw), pts)
                ij = np.clip(np.floor((u + rc) / cell).astype(int), 0, n_h - 1)
                hist[k] = np.bincount(ij[:, 0] * n_h + ij[:, 1],
                                      minlength=n_h * n_h).reshape(n_h, n_h)
            hist_f = fft.rfft2(hist, s=shape, axes=(1, 2), workers=-1)
            # corr[k] = sum_u field[k + u] hist[u]: the score of translation offset k
            corr = fft.irfft2(np.conj(hist_f) * field_f[None], s=shape, axes=(1, 2),
                              workers=-1)
            score[start:start + len(chunk)] += corr[:, :n_t, :n_t]
    best = score.reshape(len(yaws), -1)
    arg = best.argmax(1)
    peak = best[np.arange(len(yaws)), arg]
    out: list[tuple[float, Pose]] = []
    for k in np.argsort(-peak):
        yaw = float(yaws[k])
        if any(abs(wrap_angle(yaw - p[2])) < math.radians(10.0) for _, p in out):
            continue
        ix, iy = np.unravel_index(arg[k], (n_t, n_t))
        off = (np.array([ix, iy]) - (n_t - 1) / 2.0) * cell
        pose = (float(t0[0] + off[0]), float(t0[1] + off[1]), wrap_angle(yaw))
        out.append((float(peak[k]), pose))
        if len(out) == params.candidates:
            break
    return out


@dataclass
class _Stats:
    n_inliers: int
    n_points: int
    n_conflicts: int
    rms: float
    constraint: float

    @property
    def score(self) -> float:
        return float(self.n_inliers - self.n_conflicts)


def _conflicts(prep: _Prepared, p: np.ndarray) -> int:
    """Laser points (in the reference frame at the laser's stamp) that lie clearly in front of
    the reference's returns on the beams they fall on: where the reference saw through."""
    q = transform_points(relative(prep.pair.motion, IDENTITY), p)
    rho = np.hypot(q[:, 0], q[:, 1])
    ref = prep.pair.reference
    idx = np.round(ref.beam_index(np.arctan2(q[:, 1], q[:, 0]))).astype(int)
    seen = (idx >= 0) & (idx < ref.n_beams) & (rho > 0.3)
    r = np.where(ref.valid, ref.ranges, np.nan)
    padded = np.concatenate([[np.nan], r, [np.nan]])
    with np.errstate(invalid="ignore"):
        around = np.stack([padded[np.clip(idx + o, 0, ref.n_beams + 1)] for o in (0, 1, 2)])
        nearest = np.where(np.isnan(around), np.inf, around).min(0)
        known = ~np.all(np.isnan(around), axis=0)
        return int((seen & known & (nearest > rho + np.maximum(0.3, 0.05 * rho))).sum())


def _stats(preps: Sequence[_Prepared], pose: Pose, params: MatchParams) -> _Stats:
    """Inliers, conflicts, RMS and constraint strength of `pose` over the pairs."""
    gate = params.icp.gates_m[-1]
    n_in = n_pts = n_conf = 0
    sq = 0.0
    normals = []
    for prep in preps:
        ok, _, _, n, r = matches(prep, pose, gate)
        all_p = transform_points(pose, prep.laser)
        n_in += int(ok.sum())
        n_pts += len(prep.laser)
        sq += float((r ** 2).sum())
        normals.append(n)
        n_conf += _conflicts(prep, all_p[~ok])
    rms = math.sqrt(sq / n_in) if n_in else math.inf
    return _Stats(n_in, n_pts, n_conf, rms, constraint(np.concatenate(normals)))


# -- the estimate ----------------------------------------------------------------------------

def _fmt(pose: Pose) -> str:
    return f"x {pose[0]:.3f} m, y {pose[1]:.3f} m, yaw {math.degrees(pose[2]):.1f} deg"


def estimate_mount(pairs: Sequence[ScanPair], guess: Pose = IDENTITY,
                   reference_mount: Pose = IDENTITY, params: MatchParams = MatchParams(),
                   progress: Progress | None = None) -> MountEstimate:
    """The laser's pose in the reference laser's frame (and in the base frame) from `pairs`,
    searched globally in yaw and within `params.search_radius_m` of `guess`'s translation."""
    if not pairs:
        raise MountEstimateError("no pairs of scans to match")
    preps = [_Prepared.of(p, params) for p in pairs]
    sel = np.unique(np.round(np.linspace(0, len(preps) - 1, min(params.coarse_pairs,
                                                                len(preps)))).astype(int))
    coarse = [preps[i] for i in sel]
    tried: list[tuple[_Stats, Fit]] = []
    for _, pose in _coarse_candidates(coarse, guess, params):
        fit = icp(coarse, pose, params.icp)
        tried.append((_stats(coarse, fit.pose, params), fit))
        if progress is not None:
            progress.update(1)
    tried.sort(key=lambda sf: -sf[0].score)
    best_stats, best_fit = tried[0]
    runner_up = 0.0
    for stats, fit in tried[1:]:
        dp = best_fit.pose
        if (math.hypot(fit.pose[0] - dp[0], fit.pose[1] - dp[1]) > 0.2
                or abs(wrap_angle(fit.pose[2] - dp[2])) > math.radians(3.0)):
            runner_up = max(0.0, stats.score) / max(best_stats.score, 1e-9)
            break
    fit = icp(preps, best_fit.pose, params.icp, gates=params.icp.gates_m[-2:])
    stats = _stats(preps, fit.pose, params)
    _check(stats, fit, len(preps), params)
    spread = _spread(preps, fit.pose, params, progress)
    rel = (float(fit.pose[0]), float(fit.pose[1]), wrap_angle(float(fit.pose[2])))
    mount = compose(reference_mount, rel)
    return MountEstimate(rel, (float(mount[0]), float(mount[1]), wrap_angle(mount[2])),
                         reference_mount,
                         stats.rms, stats.n_inliers / max(stats.n_points, 1), stats.n_inliers,
                         stats.n_points, _conflict_fraction(stats), len(preps), spread,
                         runner_up)


def _conflict_fraction(s: _Stats) -> float:
    return s.n_conflicts / max(s.n_points, 1)


def _check(s: _Stats, fit: Fit, n_pairs: int, params: MatchParams) -> None:
    """Refuse an estimate the scans do not support: too few inliers, a constraint in one
    direction only, no convergence, or a contradiction of the reference's free space."""
    frac = s.n_inliers / max(s.n_points, 1)
    if frac < params.min_inlier_fraction or s.n_inliers < params.min_inliers_per_pair * n_pairs:
        raise MountEstimateError(
            f"overlap too small: {s.n_inliers} of {s.n_points} laser points ({100 * frac:.1f} %) "
            f"lie on the reference's surfaces (need {100 * params.min_inlier_fraction:.0f} % and "
            f"{params.min_inliers_per_pair} per pair); the lasers must see common static "
            f"structure")
    if s.constraint < params.min_constraint:
        raise MountEstimateError(
            f"the overlap fixes the mount in one direction only (its surfaces are nearly "
            f"parallel: constraint {s.constraint:.3f} < {params.min_constraint}); use scans of "
            f"a place with walls in two directions")
    if not fit.converged:
        raise MountEstimateError(f"the match did not converge in {params.icp.max_iterations} "
                                 f"iterations (last pose {_fmt(fit.pose)}); the lasers may "
                                 f"see too little common structure")
    cf = _conflict_fraction(s)
    if cf > params.max_conflict_fraction:
        raise MountEstimateError(
            f"no consistent overlap: {100 * cf:.1f} % of the laser's points lie where the "
            f"reference laser saw through (max {100 * params.max_conflict_fraction:.0f} %); the "
            f"lasers see too little common structure, or the scene is ambiguous (try --guess)")


def _spread(preps: Sequence[_Prepared], pose: Pose, params: MatchParams,
            progress: Progress | None) -> Pose:
    """Standard deviation over pairs of each pair's own refinement from the pooled pose."""
    each = []
    for prep in preps:
        fit = icp([prep], pose, params.icp, gates=params.icp.gates_m[-1:])
        ok, *_ = matches(prep, fit.pose, params.icp.gates_m[-1])
        if fit.converged and ok.sum() >= params.min_inliers_per_pair:
            each.append((fit.pose[0], fit.pose[1], wrap_angle(fit.pose[2] - pose[2])))
        if progress is not None:
            progress.update(1)
    if len(each) < 2:
        return (math.nan, math.nan, math.nan)
    sd = np.std(np.array(each), axis=0, ddof=1)
    return (float(sd[0]), float(sd[1]), float(sd[2]))


# -- reading a log ---------------------------------------------------------------------------

def log_odometry(mcap: McapLog, topic: str | None = None, odom_frame: str = "odom"
                 ) -> tuple[OdometryTrack | None, str]:
    """The log's odometry and where it came from: the Odometry topic (`topic`, or the only
    one), else /tf's `odom_frame` -> base, else (None, 'none')."""
    topics = mcap.topics()
    odom_topics = [t for t, i in topics.items() if i.schema == ODOMETRY]
    if topic is not None and topic not in odom_topics:
        raise ValueError(f"{mcap.path}: no Odometry topic '{topic}'; it has "
                         f"{odom_topics or 'none'}")
    if topic is None and len(odom_topics) > 1:
        raise ValueError(f"{mcap.path}: several Odometry topics {odom_topics}; choose one "
                         f"(--odom-topic)")
    topic = topic or (odom_topics[0] if odom_topics else None)
    if topic is not None:
        poses = list(mcap.odometry(topic))
        source = f"Odometry topic {topic}"
    else:
        poses = ([p for p in mcap.transforms(["/tf"]) if p.parent == odom_frame]
                 if "/tf" in topics else [])
        poses = [p for p in poses if p.child == poses[0].child] if poses else []
        source = f"/tf {odom_frame} -> {poses[0].child}" if poses else "none"
    if not poses:
        return None, "none"
    track = OdometryTrack([p.stamp for p in poses], [(p.x, p.y, p.phi) for p in poses],
                          f"{mcap.path}: {source}")
    return track, source


def read_log(log: str | Path | McapLog, reference_topic: str, laser_topic: str,
             odom_topic: str | None = None, progress: Progress | None = None) -> LogScans:
    """Both lasers' scans and the odometry of an MCAP log (errors name the file and topic)."""
    if reference_topic == laser_topic:
        raise ValueError(f"the reference and the laser are the same topic '{laser_topic}'")
    mcap = log if isinstance(log, McapLog) else McapLog(log)
    scan_topics = mcap.scan_topics()
    for t in (reference_topic, laser_topic):
        if t not in scan_topics:
            raise ValueError(f"{mcap.path}: no LaserScan topic '{t}'; LaserScan topics: "
                             f"{scan_topics or 'none'}")
    out: dict[str, list[Scan]] = {}
    for t in (reference_topic, laser_topic):
        out[t] = []
        for scan in mcap.scans(t):
            out[t].append(scan)
            if progress is not None:
                progress.update(1)
    odometry, source = log_odometry(mcap, odom_topic)
    return LogScans(out[reference_topic], out[laser_topic], odometry, source)
