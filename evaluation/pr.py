"""Precision/recall curves over every distinct score, and their AP, peak-F1 and EER.

At threshold t the detections with score >= t are kept; TP(t) is the sum of their matching gains
(see `evaluation.matching`), P = TP / kept, R = TP / n_gt. The curve has one point per distinct
score, in decreasing threshold order (recall never decreases along it).

- AP: area under the raw curve, by the trapezoid rule over its points, with the curve extended
  from its first point horizontally to recall 0 (no interpolation, no monotone envelope), so a
  perfect detector gets 1 whatever its scores.
- peak-F1: the largest 2PR / (P + R) over the points (0 where P + R = 0).
- EER: (P + R) / 2 at the point where |P - R| is least (the highest such threshold on a tie),
  over the points with TP > 0 only: a point without a true positive has P = R = 0, a degenerate
  "crossing" (it is the first point whenever the top-scoring detection is a false positive) that
  would make the EER 0; with no such point at all the EER is 0.

With no ground truth recall is undefined and the three numbers are None; with ground truth but
no detections they are 0.

Per class, a match needs a ground-truth centre of that class, and each detection is scored by
its class score (`evaluation.frames`). Which detections are candidates (`per_class`):
- ``all`` (default): every detection with a class score above 0, as the DROW paper's public
  evaluation does (each voting maximum is a detection of every class, scored by that class's
  grid value): a detection whose most probable class is wrong still counts for the right class,
  at its lower score;
- ``argmax``: only the detections whose most probable class is c (one class per detection,
  what a consumer of `class` sees).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from evaluation.frames import EvalFrames
from evaluation.matching import distances, prefix_gains, within


@dataclass(frozen=True)
class PRCurve:
    """One precision/recall curve: per distinct threshold (descending) P, R, TP and kept count."""

    thresholds: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    tp: np.ndarray
    n_kept: np.ndarray
    n_gt: int
    n_det: int

    def __len__(self) -> int:
        return int(self.thresholds.size)


def pr_curve(scores: np.ndarray, gains: np.ndarray, n_gt: int) -> PRCurve:
    """The curve of detections with `scores` (D,) and matching `gains` (D,) 0/1 over all frames.

    Exact with ties: a point is taken only after the last detection of each score group.
    """
    scores = np.asarray(scores, dtype=np.float64).ravel()
    gains = np.asarray(gains).ravel()
    if scores.shape != gains.shape:
        raise ValueError(f"scores {scores.shape} and gains {gains.shape} differ in shape")
    order = np.argsort(-scores, kind="stable")
    s = scores[order]
    tp_all = np.cumsum(gains[order], dtype=np.int64)
    # last index of each group of equal scores
    ends = np.flatnonzero(np.append(s[1:] != s[:-1], True)) if s.size else np.zeros(0, np.intp)
    tp = tp_all[ends]
    kept = ends.astype(np.int64) + 1
    precision = tp / kept if kept.size else np.zeros(0)
    recall = tp / n_gt if n_gt > 0 else np.full(tp.shape, np.nan)
    return PRCurve(s[ends], precision.astype(np.float64), recall.astype(np.float64), tp, kept,
                   int(n_gt), int(scores.size))


def average_precision(curve: PRCurve) -> float | None:
    """Area under the raw curve (trapezoids; extended flat from the first point to recall 0)."""
    if curve.n_gt == 0:
        return None
    if len(curve) == 0:
        return 0.0
    r = np.concatenate([[0.0], curve.recall])
    p = np.concatenate([curve.precision[:1], curve.precision])
    return float(np.sum(np.diff(r) * (p[1:] + p[:-1]) * 0.5))


def f1_scores(curve: PRCurve) -> np.ndarray:
    """2PR / (P + R) at each point of the curve (0 where P + R = 0)."""
    p, r = curve.precision, curve.recall
    den = p + r
    return np.where(den > 0, 2 * p * r / np.where(den > 0, den, 1.0), 0.0)


def peak_f1(curve: PRCurve) -> tuple[float | None, int | None]:
    """(max F1, index of its point); (None, None) without ground truth, (0, None) without a
    point that has a true positive (no threshold is better than another there)."""
    if curve.n_gt == 0:
        return None, None
    if len(curve) == 0 or not (curve.tp > 0).any():
        return 0.0, None
    f1 = f1_scores(curve)
    k = int(np.argmax(f1))
    return float(f1[k]), k


def equal_error_rate(curve: PRCurve) -> tuple[float | None, int | None]:
    """((P + R) / 2 where |P - R| is least among points with TP > 0, index of that point);
    (None, None) without ground truth, (0, None) without a point that has a true positive."""
    if curve.n_gt == 0:
        return None, None
    valid = np.flatnonzero(curve.tp > 0)
    if valid.size == 0:
        return 0.0, None
    k = int(valid[np.argmin(np.abs(curve.precision[valid] - curve.recall[valid]))])
    return float(0.5 * (curve.precision[k] + curve.recall[k])), k


def summary(curve: PRCurve) -> dict:
    """The numbers metrics.json keeps per class and radius (plain JSON types, None for null)."""
    f1, k = peak_f1(curve)
    e, _ = equal_error_rate(curve)
    return {
        "ap": average_precision(curve),
        "peak_f1": f1,
        "eer": e,
        "n_gt": curve.n_gt,
        "n_det": curve.n_det,
        "threshold_at_peak_f1": None if k is None else float(curve.thresholds[k]),
        "precision_at_peak_f1": None if k is None else float(curve.precision[k]),
        "recall_at_peak_f1": None if k is None else float(curve.recall[k]),
        "max_recall": max_recall(curve),
    }


def max_recall(curve: PRCurve) -> float | None:
    """The highest recall the curve reaches, every detection kept: the share of the ground
    truth that any detection of the mode matches at all (None without ground truth). A side
    whose AP is lower for want of reach misses objects outright; one of equal reach ranks
    worse."""
    if curve.n_gt == 0:
        return None
    return float(curve.recall.max()) if len(curve) else 0.0


# -- matching every frame for every class and radius ----------------------------------------

AGNOSTIC = "agnostic"


@dataclass(frozen=True)
class ModeMatches:
    """Matching results of one class (or the agnostic case) at every radius over all frames.

    Detections of the mode are `det_index` (into the `EvalFrames` arrays), sorted by frame, then
    decreasing `scores`; frame f's are ``det_start[f]:det_start[f+1]``; `gains[r]` are their
    matching gains at `radii[r]`. Ground truth likewise in `gt_index` / `gt_start`.
    """

    name: str
    radii: tuple[float, ...]
    det_index: np.ndarray
    scores: np.ndarray
    det_start: np.ndarray
    gt_index: np.ndarray
    gt_start: np.ndarray
    gains: np.ndarray

    @property
    def n_gt(self) -> int:
        return int(self.gt_index.size)

    def curve(self, radius: float) -> PRCurve:
        return pr_curve(self.scores, self.gains[self.radii.index(radius)], self.n_gt)


def _mode_rows(frame: np.ndarray, n_frames: int, keep: np.ndarray, score: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """Indices of kept rows sorted by (frame, -score, index) and per-frame offsets."""
    idx = np.flatnonzero(keep)
    order = np.lexsort((idx, -score[idx], frame[idx]))
    idx = idx[order]
    start = np.searchsorted(frame[idx], np.arange(n_frames + 1)).astype(np.intp)
    return idx, start


PerClass = Literal["all", "argmax"]
PER_CLASS_MODES: tuple[str, ...] = ("all", "argmax")


def match_frames(frames: EvalFrames, radii: tuple[float, ...], per_class: PerClass = "all"
                 ) -> dict[str, ModeMatches]:
    """Agnostic and per-class matching gains of every frame at every radius (`EvalFrames`).

    `per_class` picks the candidate detections of each class (see the module doc).
    """
    if per_class not in PER_CLASS_MODES:
        raise ValueError(f"per_class must be one of {list(PER_CLASS_MODES)}, got {per_class!r}")
    radii = tuple(float(r) for r in radii)
    by_size = sorted(range(len(radii)), key=lambda k: -radii[k])  # largest first
    det_frame, gt_frame = frames.det_frame, frames.gt_frame
    modes: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = [
        (AGNOSTIC, np.ones(det_frame.size, bool), frames.det_score, np.ones(gt_frame.size, bool))]
    for ci, c in enumerate(frames.classes):
        keep = (frames.det_cls == ci if per_class == "argmax"
                else frames.det_class_score[:, ci] > 0)
        modes.append((c, keep, frames.det_class_score[:, ci], frames.gt_cls == ci))
    out = {}
    for name, det_keep, score, gt_keep in modes:
        d_idx, d_start = _mode_rows(det_frame, frames.n_frames, det_keep, score)
        g_idx, g_start = _mode_rows(gt_frame, frames.n_frames, gt_keep,
                                    np.zeros(gt_frame.size))
        gains = np.zeros((len(radii), d_idx.size), dtype=np.int8)
        d_xy, g_xy = frames.det_xy[d_idx], frames.gt_xy[g_idx]
        for f in np.flatnonzero((np.diff(d_start) > 0) & (np.diff(g_start) > 0)):
            ds, de, gs, ge = d_start[f], d_start[f + 1], g_start[f], g_start[f + 1]
            dist = distances(d_xy[ds:de], g_xy[gs:ge])
            for k in by_size:
                adj = within(dist, radii[k])
                if not adj.any():
                    break  # smaller radii have no pairs either
                gains[k, ds:de] = prefix_gains(adj)
        out[name] = ModeMatches(name, radii, d_idx, score[d_idx], d_start, g_idx, g_start, gains)
    return out
