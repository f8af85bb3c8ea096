"""Training targets of DROW windows, and the inverse map from predicted offsets to votes.

A window (beam at depth r, angle phi) takes the class of the closest annotated centre within that
class's radius of the beam's point; its offset target is that centre in the window's own frame
(y along the ray, x to the left): ``dx = r_o sin(phi_o - phi)``, ``dy = r_o cos(phi_o - phi) - r``.
Label 0 is background, label 1 + k is ``classes[k]``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from drow_detect.data.ground_truth import Annotations


def polar_to_offsets(r: np.ndarray, phi: np.ndarray, r_o: np.ndarray,
                     phi_o: np.ndarray) -> np.ndarray:
    """Offsets (..., 2) = (dx, dy) of objects at polar (r_o, phi_o) seen from beams (r, phi)."""
    d = np.asarray(phi_o) - np.asarray(phi)
    return np.stack([r_o * np.sin(d), r_o * np.cos(d) - r], axis=-1)


def offsets_to_xy(r: np.ndarray, phi: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Laser-frame points (..., 2) the offsets (dx, dy) of beams (r, phi) point at (votes).

    Inverse of `polar_to_offsets`: the object is at ``r + dy`` along the ray, ``dx`` to its left.
    Per-class offsets (M, C, 2) of beams (M,) give a point per class, (M, C, 2).
    """
    r, phi = np.asarray(r), np.asarray(phi)
    if offsets.ndim == r.ndim + 2:                  # one pair per class
        r, phi = r[..., None], phi[..., None]
    c, s = np.cos(phi), np.sin(phi)
    along = r + offsets[..., 1]
    dx = offsets[..., 0]
    return np.stack([along * c - dx * s, along * s + dx * c], axis=-1)


def window_targets(r: np.ndarray, phi: np.ndarray, annotations: Annotations,
                   classes: Sequence[str], radius: Mapping[str, float]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Labels (N,) int64 and offset targets (N, 2) of the windows at beams (r, phi).

    `r` should be the filled ranges (no-return = padding depth), so those beams stay background.
    Background windows get zero offsets. A class missing from `annotations` has no centres.
    """
    r = np.asarray(r, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    n = r.shape[0]
    labels = np.zeros(n, dtype=np.int64)
    offsets = np.zeros((n, 2))
    pts = np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)
    best = np.full(n, np.inf)
    best_rp = np.zeros((n, 2))
    for k, cls in enumerate(classes):
        rp = annotations.centres.get(cls)
        if rp is None or len(rp) == 0:
            continue
        rp = np.asarray(rp, dtype=np.float64).reshape(-1, 2)
        xy = np.stack([rp[:, 0] * np.cos(rp[:, 1]), rp[:, 0] * np.sin(rp[:, 1])], axis=1)
        dist = np.linalg.norm(pts[:, None, :] - xy[None, :, :], axis=2)   # (N, m)
        j = np.argmin(dist, axis=1)
        d = dist[np.arange(n), j]
        take = (d <= radius[cls]) & (d < best)
        best[take] = d[take]
        labels[take] = 1 + k
        best_rp[take] = rp[j[take]]
    fg = labels > 0
    offsets[fg] = polar_to_offsets(r[fg], phi[fg], best_rp[fg, 0], best_rp[fg, 1])
    return labels, offsets
