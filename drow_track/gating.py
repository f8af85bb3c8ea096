"""Gating: which detections may belong to which track hypothesis.

`gate_mask` is the tracker's path: a distance bound first (the Euclidean cap, or nearer, what
the chi-square gate allows; a k-d tree once the problem is large), the Mahalanobis distance
only for the pairs within it, so dense clutter costs about the number of nearby pairs rather
than tracks x detections.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .motion import inv2

DENSE_PAIRS = 20_000  # up to this many (row, detection) pairs the dense distance test is faster


def mahalanobis2(x: np.ndarray, S: np.ndarray, z: np.ndarray) -> np.ndarray:
    """d2[h, j] = y' S_h^-1 y with y = z_j - H x_h, for x (h, 4), S (h, 2, 2), z (m, 2)."""
    Sinv, _ = inv2(S)
    y = z[None, :, :] - x[:, None, :2]  # (h, m, 2)
    return (
        Sinv[:, None, 0, 0] * y[..., 0] ** 2
        + (Sinv[:, None, 0, 1] + Sinv[:, None, 1, 0]) * y[..., 0] * y[..., 1]
        + Sinv[:, None, 1, 1] * y[..., 1] ** 2
    )


def gate(
    x: np.ndarray, S: np.ndarray, z: np.ndarray, chi2: float, euclid: float
) -> tuple[np.ndarray, np.ndarray]:
    """Gate mask (h, m) and d2: inside when d2 <= chi2 and |z - H x| <= euclid."""
    if len(x) == 0 or len(z) == 0:
        return np.zeros((len(x), len(z)), dtype=bool), np.zeros((len(x), len(z)))
    d2 = mahalanobis2(x, S, z)
    dist2 = ((z[None, :, :] - x[:, None, :2]) ** 2).sum(-1)
    return (d2 <= chi2) & (dist2 <= euclid * euclid), d2


def near_pairs(xy: np.ndarray, z: np.ndarray, radius: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row, detection) index pairs with |z_j - xy_i| <= radius (a scalar or one per row)."""
    if len(xy) == 0 or len(z) == 0:
        e = np.zeros(0, dtype=np.int64)
        return e, e
    r = np.broadcast_to(np.asarray(radius, dtype=float), (len(xy),))
    if len(xy) * len(z) <= DENSE_PAIRS:
        dist2 = ((z[None, :, :] - xy[:, None, :]) ** 2).sum(-1)
        i, j = np.nonzero(dist2 <= (r * r)[:, None])
        return i.astype(np.int64), j.astype(np.int64)
    found = cKDTree(xy).sparse_distance_matrix(cKDTree(z), float(r.max()), output_type="ndarray")
    near = found["v"] <= r[found["i"]]
    return found["i"][near].astype(np.int64), found["j"][near].astype(np.int64)


def gate_mask(x: np.ndarray, S: np.ndarray, z: np.ndarray, chi2: float, euclid: float) -> np.ndarray:
    """The gate mask (h, m) of `gate`, computing d2 only for the pairs that can pass.

    d2 <= chi2 implies |y|^2 <= chi2 lambda_max(S), so each row looks only within
    min(euclid, sqrt(chi2 lambda_max(S))) of its prediction; the result equals `gate`'s.
    """
    mask = np.zeros((len(x), len(z)), dtype=bool)
    if len(x) == 0 or len(z) == 0:
        return mask
    a, b, d = S[:, 0, 0], 0.5 * (S[:, 0, 1] + S[:, 1, 0]), S[:, 1, 1]
    lam = 0.5 * (a + d) + np.sqrt(0.25 * (a - d) ** 2 + b * b)
    with np.errstate(invalid="ignore"):
        reach = np.sqrt(chi2 * lam * (1.0 + 1e-9))
    radius = np.where(reach < euclid, reach, euclid)  # NaN S: the Euclidean cap decides
    i, j = near_pairs(x[:, :2], z, radius)
    if len(i) == 0:
        return mask
    Sinv, _ = inv2(S)
    Si = Sinv[i]
    y = z[j] - x[i, :2]
    d2 = Si[:, 0, 0] * y[:, 0] ** 2 + (Si[:, 0, 1] + Si[:, 1, 0]) * y[:, 0] * y[:, 1] + Si[:, 1, 1] * y[:, 1] ** 2
    ok = d2 <= chi2
    mask[i[ok], j[ok]] = True
    return mask


def gate_any_model(
    x: np.ndarray, S: np.ndarray, z: np.ndarray, chi2: float, euclid: float
) -> np.ndarray:
    """Gate mask (h, m) of IMM hypotheses, per-model x (h, M, 4), S (h, M, 2, 2): inside any model's gate.

    The moment-matched prediction of a target that starts to move from the near-stationary
    model lies between the models, and its gate can miss a detection that the constant-velocity
    model predicts well; the mixture likelihood of the score already weighs both models.
    """
    h, M = x.shape[:2]
    inside = gate_mask(x.reshape(h * M, 4), S.reshape(h * M, 2, 2), z, chi2, euclid)
    return inside.reshape(h, M, len(z)).any(axis=1)
