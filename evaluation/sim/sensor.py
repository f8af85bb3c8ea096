"""The laser's measurement model, applied to the exact ray-cast distances.

Per beam, in this order: mixed pixels at depth edges (a beam at an edge returns a value between
the foreground and background depth), Gaussian range noise with sigma(r) = a + b r, and no-returns
(random dropouts, per-material no-return probability on dark/shiny/glass surfaces, grazing
incidence); readings outside [range_min, range_max] are no-returns too. No-return is +inf.

The number of random draws per scan depends only on the exact hits (the edges between hit beams,
the hit beams, the beams), never on the noise, dropout or mixed-pixel settings: with the same
generator state, changing those settings re-scales or re-thresholds the same random numbers
(common random numbers), so an ablation of them is paired beam by beam.
"""

from __future__ import annotations

import numpy as np

from evaluation.sim.config import MATERIAL_NAMES, SensorConfig
from evaluation.sim.raycast import Hits


def material_tables(cfg: SensorConfig) -> tuple[np.ndarray, np.ndarray]:
    """(no_return_p, transmit_p) per material index."""
    mats = [getattr(cfg.materials, m) for m in MATERIAL_NAMES]
    return (np.array([m.no_return_p for m in mats]), np.array([m.transmit_p for m in mats]))


def noise_sigma(r: np.ndarray, cfg: SensorConfig) -> np.ndarray:
    """Range noise standard deviation sigma(r) = a + b r."""
    return cfg.noise_a + cfg.noise_b * r


def measure(hits: Hits, prim_mat: np.ndarray, no_return_p: np.ndarray, cfg: SensorConfig,
            rng: np.random.Generator) -> np.ndarray:
    """Ranges (inf = no return) from exact hits; `prim_mat` maps primitive index to material."""
    r = hits.dist.copy()
    n = r.size
    hit = np.isfinite(r)
    # mixed pixels: at an edge between beams i and i + 1 one of the two reads in between
    both = hit[:-1] & hit[1:]
    jump = np.abs(np.diff(np.where(hit, r, 0.0)))
    edges = np.flatnonzero(both & (jump > cfg.mixed_edge_m))
    if edges.size:  # draws for every edge, whatever mixed_pixel_p (fixed stream use)
        mixed = rng.random(edges.size) < cfg.mixed_pixel_p
        side = rng.random(edges.size) < 0.5
        frac = rng.uniform(0.1, 0.9, edges.size)
        edges, side, frac = edges[mixed], side[mixed], frac[mixed]
        if edges.size:
            beam = edges + side
            near = np.minimum(r[edges], r[edges + 1])
            far = np.maximum(r[edges], r[edges + 1])
            r[beam] = near + frac * (far - near)
    r[hit] += rng.standard_normal(int(hit.sum())) * noise_sigma(r[hit], cfg)
    # no-returns
    p_keep = np.full(n, 1.0 - cfg.dropout_p)
    idx = np.flatnonzero(hit)
    p_keep[idx] *= 1.0 - no_return_p[prim_mat[hits.prim[idx]]]
    p_keep[idx] *= np.where(hits.cos_inc[idx] < cfg.grazing_cos, 1.0 - cfg.grazing_p, 1.0)
    drop = rng.random(n) >= p_keep
    r[drop | ~hit] = np.inf
    r[(r < cfg.range_min) | (r > cfg.range_max)] = np.inf
    return r
