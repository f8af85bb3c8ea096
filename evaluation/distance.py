"""Precision and recall at one score threshold as a function of the distance from the laser.

At threshold t, in each frame the kept detections (score >= t) are matched as in the curves
(`evaluation.matching.assign`: the same true-positive detections, their centres chosen for the
least total distance). Recall of a distance bin counts the ground-truth centres in that bin,
precision the kept detections in it (distance = range of the centre / detection from the laser).
Bins are `bin_m` wide from 0; the last bin also holds everything beyond `max_m`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from evaluation.matching import assign
from evaluation.pr import ModeMatches


@dataclass(frozen=True)
class DistanceCurve:
    """Per distance bin: counts and P / R (NaN where a bin is empty) at `threshold`."""

    name: str
    radius: float
    threshold: float
    edges: np.ndarray
    n_gt: np.ndarray
    n_gt_matched: np.ndarray
    n_det: np.ndarray
    n_det_matched: np.ndarray

    @property
    def recall(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.n_gt > 0, self.n_gt_matched / self.n_gt, np.nan)

    @property
    def precision(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.n_det > 0, self.n_det_matched / self.n_det, np.nan)

    def to_json(self) -> dict:
        def nan_none(a: np.ndarray) -> list:
            return [None if not np.isfinite(v) else float(v) for v in a]
        return {"radius": self.radius, "threshold": self.threshold,
                "bin_edges": [float(e) for e in self.edges],
                "precision": nan_none(self.precision), "recall": nan_none(self.recall),
                "n_gt": self.n_gt.tolist(), "n_det": self.n_det.tolist()}


def bin_edges(bin_m: float, max_m: float) -> np.ndarray:
    """0, bin_m, 2 bin_m, ... up to max_m (the last bin is open to the right in `bin_of`)."""
    n = max(1, int(np.ceil(max_m / bin_m - 1e-9)))
    return np.arange(n + 1) * bin_m


def bin_of(r: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Bin index of each distance; beyond the last edge counts in the last bin."""
    return np.clip(np.searchsorted(edges, r, side="right") - 1, 0, len(edges) - 2)


def distance_curve(frames, mm: ModeMatches, radius: float, threshold: float,
                   edges: np.ndarray) -> DistanceCurve:
    """P / R per distance bin for one class (or agnostic) `mm` of `frames` (`EvalFrames`)."""
    n_bins = len(edges) - 1
    g_xy = frames.gt_xy[mm.gt_index]
    d_xy = frames.det_xy[mm.det_index]
    kept = mm.scores >= threshold
    gt_hit = np.zeros(mm.gt_index.size, bool)
    det_hit = np.zeros(mm.det_index.size, bool)
    for f in range(frames.n_frames):
        ds, de, gs, ge = mm.det_start[f], mm.det_start[f + 1], mm.gt_start[f], mm.gt_start[f + 1]
        n_keep = int(kept[ds:de].sum())  # rows are in decreasing score: a prefix is kept
        if n_keep == 0 or ge == gs:
            continue
        di, gi = assign(d_xy[ds:ds + n_keep], g_xy[gs:ge], radius)
        det_hit[ds + di] = True
        gt_hit[gs + gi] = True
    g_bin = bin_of(np.hypot(g_xy[:, 0], g_xy[:, 1]), edges)
    d_bin = bin_of(np.hypot(d_xy[:, 0], d_xy[:, 1]), edges)
    return DistanceCurve(
        mm.name, float(radius), float(threshold), edges,
        np.bincount(g_bin, minlength=n_bins), np.bincount(g_bin[gt_hit], minlength=n_bins),
        np.bincount(d_bin[kept], minlength=n_bins),
        np.bincount(d_bin[det_hit], minlength=n_bins))
