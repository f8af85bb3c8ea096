"""Gating: which detections may belong to which track hypothesis."""

from __future__ import annotations

import numpy as np

from .motion import inv2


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


def gate_any_model(
    x: np.ndarray, S: np.ndarray, z: np.ndarray, chi2: float, euclid: float
) -> np.ndarray:
    """Gate mask (h, m) of IMM hypotheses, per-model x (h, M, 4), S (h, M, 2, 2): inside any model's gate.

    The moment-matched prediction of a target that starts to move from the near-stationary
    model lies between the models, and its gate can miss a detection that the constant-velocity
    model predicts well; the mixture likelihood of the score already weighs both models.
    """
    h, M = x.shape[:2]
    inside, _ = gate(x.reshape(h * M, 4), S.reshape(h * M, 2, 2), z, chi2, euclid)
    return inside.reshape(h, M, len(z)).any(axis=1)
