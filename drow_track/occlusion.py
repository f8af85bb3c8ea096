"""Occlusion-aware detection probability: a track behind a nearer confirmed track is not seen.

A laser cannot see an object whose bearing from the sensor lies within the angular half-width
asin(w / r_j) of a nearer object j; such a track gets P_D = occluded_detection_prob, so that its
misses cost little and stray detections do not pull it away while it is hidden.
"""

from __future__ import annotations

import numpy as np


def detection_probability(
    xy: np.ndarray,
    tid: np.ndarray,
    occluder: np.ndarray,
    sensor: np.ndarray | None,
    p_d: float,
    p_d_occluded: float,
    half_width: float,
) -> np.ndarray:
    """P_D of each hypothesis at positions xy (h, 2); occluder marks the rows that can hide others."""
    pd = np.full(len(xy), p_d)
    if sensor is None or len(xy) == 0 or not occluder.any():
        return pd
    rel = xy - np.asarray(sensor, dtype=float)[None, :]
    r = np.hypot(rel[:, 0], rel[:, 1])
    a = np.arctan2(rel[:, 1], rel[:, 0])
    j = np.nonzero(occluder)[0]
    rj = np.maximum(r[j], 1e-6)
    width = np.arcsin(np.minimum(1.0, half_width / rj))
    da = np.abs((a[:, None] - a[None, j] + np.pi) % (2 * np.pi) - np.pi)
    hidden = (da < width[None, :]) & (r[j][None, :] + half_width < r[:, None])
    hidden &= tid[:, None] != tid[None, j]
    pd[hidden.any(axis=1)] = p_d_occluded
    return pd
