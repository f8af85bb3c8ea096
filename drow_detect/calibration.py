"""Detection scores as probabilities: a per-class logistic map fitted on tuning data.

The voting score s = 1 - exp(-v / score_scale) ranks detections but is no probability: on real
scans a wall end scores 0.9 as easily as a person. For a detection of class c (its most probable
class) with class belief p_c, the calibrated score is

    q = sigmoid(a_c logit(s) + b_c log(p_c) + c_c),

Platt scaling with the class belief as a second feature, fitted per class by maximum likelihood
(`scipy.optimize.minimize`) on whether each tuning detection is a true positive of its class.
With a_c, b_c >= 0 it is monotone in s and p_c. Operating thresholds are the peak-F1 points of
the calibrated per-class curves on the same data (`evaluation.calibrate`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import minimize
from scipy.special import expit, log_expit

from drow_detect.config import CalibrationConfig

EPS = 1e-6


def features(score: np.ndarray, p_class: np.ndarray) -> np.ndarray:
    """(n, 2) logistic features of detections: logit(s), log(p_c), both clipped away from 0/1."""
    s = np.clip(np.asarray(score, dtype=np.float64), EPS, 1 - EPS)
    p = np.clip(np.asarray(p_class, dtype=np.float64), EPS, 1.0)
    return np.stack([np.log(s) - np.log1p(-s), np.log(p)], axis=-1)


def calibrated(score: np.ndarray, p_class: np.ndarray, labels: Sequence[int] | np.ndarray,
               classes: Sequence[str], cfg: CalibrationConfig) -> np.ndarray:
    """Calibrated scores (n,) of detections with voting `score`, own-class belief `p_class` and
    class index `labels`; a class without coefficients keeps its voting score (as an
    uncalibrated detector publishes it)."""
    score = np.asarray(score, dtype=np.float64)
    p_class = np.asarray(p_class, dtype=np.float64)
    labels = np.asarray(labels, dtype=np.intp)
    out = score.copy()
    if not cfg.coefficients or out.size == 0:
        return out
    x = features(score, p_class)
    for k, c in enumerate(classes):
        abc = cfg.coefficients.get(c)
        rows = labels == k
        if abc is None or not rows.any():
            continue
        a, b, c0 = abc
        out[rows] = expit(a * x[rows, 0] + b * x[rows, 1] + c0)
    return out


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1e-3,
                 weight: np.ndarray | None = None) -> tuple[float, ...]:
    """(w_1 .. w_k, c) maximising the likelihood of y (0/1) under sigmoid(x w + c), every w_j >= 0.

    `x` is (n, k); two columns (logit(s), log(p_c)) give this module's (a, b, c). Slopes are kept
    non-negative so that the map is monotone in every feature. A small L2 penalty on the slopes
    keeps the fit finite when the data separate perfectly. `weight` (one per sample, > 0) weighs
    each sample's log-likelihood (e.g. every data source equally, whatever its size); None: all
    equal.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).ravel()
    if x.ndim != 2 or x.shape[0] != y.size or y.size == 0 or x.shape[1] == 0:
        raise ValueError(f"need an (n, k) feature array and one 0/1 label per row, got "
                         f"{x.shape} features for {y.size} labels")
    if not np.isfinite(x).all():
        raise ValueError("features must be finite")
    if not np.isin(y, (0.0, 1.0)).all():
        raise ValueError("labels must be 0 or 1")
    sw = np.ones_like(y) if weight is None else np.asarray(weight, dtype=np.float64).ravel()
    if sw.shape != y.shape or not (np.isfinite(sw).all() and (sw > 0).all()):
        raise ValueError("need one finite, positive weight per sample")
    sw = sw / sw.mean()
    n, k = x.shape

    def loss(w: np.ndarray) -> tuple[float, np.ndarray]:
        z = x @ w[:k] + w[k]
        nll = -(sw * (y * log_expit(z) + (1 - y) * log_expit(-z))).sum() / n
        r = sw * (expit(z) - y)
        grad = np.r_[x.T @ r / n, r.sum() / n]
        grad[:k] += 2 * l2 * w[:k]
        return nll + l2 * float(w[:k] @ w[:k]), grad

    rate = np.clip(np.average(y, weights=sw), EPS, 1 - EPS)
    w0 = np.zeros(k + 1)
    w0[0] = 1.0
    w0[k] = float(np.log(rate / (1 - rate)) - x[:, 0].mean())
    res = minimize(loss, w0, jac=True, method="L-BFGS-B",
                   bounds=[(0.0, None)] * k + [(None, None)])
    return tuple(float(v) for v in res.x)


def expected_calibration_error(score: np.ndarray, correct: np.ndarray, bins: int = 10
                               ) -> tuple[float, list[dict]]:
    """(ECE, bins): sum over equal-width score bins of |share correct - mean score| weighted
    by the bin's share of detections; each bin's range, count, mean score and share correct."""
    score = np.asarray(score, dtype=np.float64).ravel()
    correct = np.asarray(correct, dtype=np.float64).ravel()
    if score.shape != correct.shape:
        raise ValueError("one correctness flag per score is needed")
    edges = np.linspace(0.0, 1.0, bins + 1)
    which = np.clip(np.searchsorted(edges, score, side="right") - 1, 0, bins - 1)
    ece, rows = 0.0, []
    for b in range(bins):
        m = which == b
        k = int(m.sum())
        row = {"lo": float(edges[b]), "hi": float(edges[b + 1]), "n": k,
               "mean_score": float(score[m].mean()) if k else None,
               "accuracy": float(correct[m].mean()) if k else None}
        if k:
            ece += k / score.size * abs(row["accuracy"] - row["mean_score"])
        rows.append(row)
    return (float(ece) if score.size else 0.0), rows
