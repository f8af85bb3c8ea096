"""Training windows from real recordings of a stationary robot: labelled persons, real background.

Real labelled files (`../shared/realdata/labelled/`) are complete only inside their evaluation
region (`/ground_truth/region`): there every window takes its label as on simulated data
(`window_targets`). Outside it, people walk unlabelled, so a window there is used only when it is
provably background: its beam returns from *static structure* (walls, furniture, door frames
that stay in place through the whole recording) and no moving return lies near it. A recording
without labels (a stationary robot, people walking by) gives static background windows only.

Static structure, per beam: the median of the beam's valid readings over the recording is its
background depth b; a reading within `static_tolerance_m` (+ 1 % of the range) of b is static.
That needs the robot to stand still through the recording (every file used here does); a beam
that reads its background in fewer than `min_static_share` of the scans has no trusted
background (e.g. a doorway people keep crossing) and gives no windows outside the region. A
person who stands still through the whole recording reads as static structure: outside the
region (or in a scan without labels) such a person would be taken for background.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from drow_detect.config import DetectorConfig
from drow_detect.cutout import scan_cutouts
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.mcap_io import McapLog
from drow_detect.data.sources import ODOMETRY_SCHEMA, scan_streams
from drow_detect.scan import Scan
from drow_detect.targets import window_targets


@dataclass(frozen=True)
class StaticModel:
    """Per-beam background depth of a stationary recording (NaN: no trusted background)."""

    depth: np.ndarray  # (N,)
    tolerance_m: float

    def is_static(self, scan: Scan) -> np.ndarray:
        """(N,) bool: which valid readings of `scan` return from the static background."""
        r = np.where(scan.valid, scan.ranges, np.nan)
        tol = self.tolerance_m + 0.01 * np.nan_to_num(self.depth, nan=0.0)
        with np.errstate(invalid="ignore"):
            return scan.valid & np.isfinite(self.depth) & (np.abs(r - self.depth) <= tol)

    def decimated(self, k: int, phase: int = 0) -> "StaticModel":
        """The model of the beams `scan.decimated(k, phase)` keeps."""
        return StaticModel(self.depth[phase::k], self.tolerance_m)


def static_model(scans: list[Scan], tolerance_m: float, min_static_share: float,
                 where: str) -> StaticModel:
    """The background depth of every beam over `scans` (one stationary laser, one geometry)."""
    if not scans:
        raise ValueError(f"{where}: no scans")
    first = scans[0]
    for i, s in enumerate(scans):
        if not s.same_geometry(first):
            raise ValueError(f"{where}: scan {i} has another geometry ({s.n_beams} beams, "
                             f"increment {s.angle_increment:.6f}) than scan 0 ({first.n_beams}, "
                             f"{first.angle_increment:.6f}); one laser per recording")
    r = np.stack([np.where(s.valid, s.ranges, np.nan) for s in scans])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # beams that never return: all NaN
        depth = np.nanmedian(r, axis=0)
    tol = tolerance_m + 0.01 * np.nan_to_num(depth, nan=0.0)
    with np.errstate(invalid="ignore"):
        share = (np.abs(r - depth) <= tol).mean(axis=0)
    depth = np.where(share >= min_static_share, depth, np.nan)
    return StaticModel(depth, tolerance_m)


@dataclass
class RealWindows:
    """Windows of real recordings with labels, offsets and where each came from."""

    windows: np.ndarray  # (M, n)
    labels: np.ndarray  # (M,) int64
    offsets: np.ndarray  # (M, 2) float32
    in_region: np.ndarray  # (M,) bool: inside a labelled region (False: static background)
    n_scans: int
    counts: dict[str, dict[str, int]]  # per file: windows by kind


def _refuse_moving_robot(log: McapLog, path: Path, max_move_m: float = 0.05,
                         max_turn_rad: float = 0.035) -> None:
    """Static structure needs a standing robot: a log whose odometry moves is refused by name."""
    topics = [t for t, info in log.topics().items() if info.schema == ODOMETRY_SCHEMA]
    for topic in topics:
        poses = np.array([(p.x, p.y, p.phi) for p in log.odometry(topic)])
        if len(poses) < 2:
            continue
        moved = float(np.hypot(*(poses[:, :2] - poses[0, :2]).T).max())
        turned = float(np.abs(np.unwrap(poses[:, 2]) - poses[0, 2]).max())
        if moved > max_move_m or turned > max_turn_rad:
            raise ValueError(f"{path}: the robot moves ({topic}: {moved:.2f} m, "
                             f"{np.degrees(turned):.1f} deg from its first pose); real "
                             f"training windows need a standing robot (static structure is a "
                             f"beam's median over the recording)")


def _scan_windows(scan: Scan, ann: Annotations | None, model: StaticModel, region,
                  config: DetectorConfig, clear_m: float):
    """One scan's kept windows, labels, offsets, in-region flags and (region, near-label,
    static) beam counts; None if it keeps none (see `recording_windows`)."""
    cut = config.cutout
    r = scan.filled(cut.padding_depth)
    valid = scan.valid
    annotated = ann is not None
    ann = ann if annotated else Annotations(scan.seq or 0, {})
    lab, off = window_targets(r, scan.angles, ann, config.classes, config.labels.radius)
    pts = np.stack([r * np.cos(scan.angles), r * np.sin(scan.angles)], axis=1)
    # only an annotated scan's region is labelled; elsewhere only static background counts
    inside = (region.contains(pts) & valid if region is not None and annotated
              else np.zeros(scan.n_beams, bool))
    static = model.is_static(scan)
    moving = valid & ~static
    clear = static.copy()
    if moving.any() and static.any():
        near = cKDTree(pts[moving]).query_ball_point(pts[static], clear_m, return_length=True)
        clear[np.flatnonzero(static)] = near == 0
    near_label = valid & (lab > 0) & ~inside
    bg = clear & ~inside & ~near_label
    keep = inside | near_label | bg
    if not keep.any():
        return None
    lab = np.where(bg, 0, lab)
    w = scan_cutouts(scan, cut)
    return (w[keep], lab[keep], np.where(bg[:, None], 0.0, off)[keep].astype(np.float32),
            (inside | near_label)[keep],
            (int(inside.sum()), int(near_label.sum()), int(bg.sum())))


def recording_windows(path: str | Path, config: DetectorConfig, tolerance_m: float = 0.08,
                      clear_m: float = 0.6, min_static_share: float = 0.5,
                      dtype: str = "float32", topic: str | None = None,
                      decimate: tuple[int, ...] = ()) -> RealWindows:
    """Windows of one stationary MCAP recording (labelled with a region, or unlabelled).

    Kept: valid beams inside the region (labels as in simulation), valid beams near a labelled
    person (a label's windows that reach out of the region), and static beams with no non-static
    return within `clear_m` (background). Everything else (possibly an unlabelled person) is left
    out. Temporal models are not supported here (single-scan inputs). `topic`: the LaserScan
    topic of a log with several; a log whose odometry moves is refused. `decimate`: each scan
    also enters once per factor k, at every k-th beam (`Scan.decimated`; the phase cycles
    with the scan): real persons and structure as a k times coarser laser sees them, each
    person with the returns of one k times as far.
    """
    path = Path(path)
    if config.temporal.scans > 1:
        raise ValueError(f"{path}: real stationary recordings give single-scan windows only; "
                         f"the config is temporal ({config.temporal.scans} scans)")
    log = McapLog(path)
    _refuse_moving_robot(log, path)
    region = log.region()
    items = [(scan, ann) for stream in scan_streams(path, False, topic)
             for scan, _, ann in stream]
    if not items:
        raise ValueError(f"{path}: no scans")
    labelled = any(a is not None for _, a in items)
    if labelled and region is None:
        raise ValueError(f"{path}: labelled, but without a /ground_truth/region; labels "
                         f"complete over the whole scan belong in train_data instead")
    model = static_model([s for s, _ in items], tolerance_m, min_static_share, str(path))
    wins, labs, offs, inreg = [], [], [], []
    n_region = n_static = n_near = 0
    views = [(scan, ann, model) for scan, ann in items]
    for k in decimate:  # the same scans as a laser of k times the angular increment sees them
        views += [(scan.decimated(k, i % k), ann, model.decimated(k, i % k))
                  for i, (scan, ann) in enumerate(items) if scan.n_beams >= 2 * k]
    for scan, ann, static_at in views:
        part = _scan_windows(scan, ann, static_at, region, config, clear_m)
        if part is None:
            continue
        w, lab, off, inside_or_near, (a, b, c) = part
        wins.append(w.astype(dtype, copy=False))
        labs.append(lab)
        offs.append(off)
        inreg.append(inside_or_near)
        n_region, n_near, n_static = n_region + a, n_near + b, n_static + c
    if not wins:
        raise ValueError(f"{path}: no usable windows (no region, no static background)")
    labels = np.concatenate(labs)
    counts = {"region": n_region, "near_label": n_near, "static_background": n_static,
              "objects": int((labels > 0).sum())}
    return RealWindows(np.concatenate(wins), labels, np.concatenate(offs), np.concatenate(inreg),
                       len(items), {str(path): counts})


def real_windows(paths: list[str] | tuple[str, ...], config: DetectorConfig,
                 tolerance_m: float = 0.08, clear_m: float = 0.6, min_static_share: float = 0.5,
                 dtype: str = "float32", topics: dict[str, str] | None = None,
                 decimate: tuple[int, ...] = ()) -> RealWindows:
    """`recording_windows` of several recordings, concatenated (`topics`: a file's scan topic)."""
    topics = topics or {}
    parts = [recording_windows(p, config, tolerance_m, clear_m, min_static_share, dtype,
                               topics.get(str(p)), decimate)
             for p in paths]
    if not parts:
        raise ValueError("no real recordings given")
    counts: dict[str, dict[str, int]] = {}
    for p in parts:
        counts.update(p.counts)
    return RealWindows(np.concatenate([p.windows for p in parts]),
                       np.concatenate([p.labels for p in parts]),
                       np.concatenate([p.offsets for p in parts]),
                       np.concatenate([p.in_region for p in parts]),
                       sum(p.n_scans for p in parts), counts)
