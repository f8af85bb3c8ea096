"""The laser's measurement model, applied to the exact ray-cast distances.

Per beam, in this order: mixed pixels at depth edges (a beam at an edge returns a value between
the foreground and background depth), Gaussian range noise with sigma(r) = a + b r, and no-returns
(random dropouts, per-material no-return probability on dark/shiny/glass surfaces, grazing
incidence); readings outside [range_min, range_max] are no-returns too. No-return is +inf.

The number of random draws per scan depends only on the exact hits (the edges between hit beams,
the hit beams, the beams), never on the noise, dropout or mixed-pixel settings: with the same
generator state, changing those settings re-scales or re-thresholds the same random numbers
(common random numbers), so an ablation of them is paired beam by beam.

Artefacts that today's default sensor does not have draw from a separate generator (`art_rng`, the
recording's `artefacts` stream) and only when switched on, so the sensor stream is untouched:
veiling (`veil_p`: at a depth edge, up to `veil_beams` beams on the far side read points strung
between the two surfaces, as the real files show), masked beams at the ends of the field of view
(`edge_mask_deg`, the housing or the robot's body), and how a no-return is written
(`no_return_codes`, see `encode_no_return`).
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
            rng: np.random.Generator, art_rng: np.random.Generator | None = None) -> np.ndarray:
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
    if cfg.veil_p > 0.0 and art_rng is not None:
        _veil(r, hits.dist, hit, cfg, art_rng)
    r[hit] += rng.standard_normal(int(hit.sum())) * noise_sigma(r[hit], cfg)
    # no-returns
    p_keep = np.full(n, 1.0 - cfg.dropout_p)
    idx = np.flatnonzero(hit)
    p_keep[idx] *= 1.0 - no_return_p[prim_mat[hits.prim[idx]]]
    p_keep[idx] *= np.where(hits.cos_inc[idx] < cfg.grazing_cos, 1.0 - cfg.grazing_p, 1.0)
    drop = rng.random(n) >= p_keep
    r[drop | ~hit] = np.inf
    r[(r < cfg.range_min) | (r > cfg.range_max)] = np.inf
    if cfg.edge_mask_deg > 0.0:
        k = int(round(cfg.edge_mask_deg / abs(cfg.angle_increment_deg)))
        if k > 0:
            r[:k] = np.inf
            r[-k:] = np.inf
    return r


def _veil(r: np.ndarray, exact: np.ndarray, hit: np.ndarray, cfg: SensorConfig,
          rng: np.random.Generator) -> None:
    """Veiling at depth edges: up to `veil_beams` beams beside the foreground surface, on the
    background side, read between the two depths (nearer the foreground close to the edge)."""
    both = hit[:-1] & hit[1:]
    jump = np.abs(np.diff(np.where(hit, exact, 0.0)))
    edges = np.flatnonzero(both & (jump > cfg.mixed_edge_m))
    if not edges.size:
        return
    veiled = edges[rng.random(edges.size) < cfg.veil_p]
    if not veiled.size:
        return
    length = rng.integers(1, cfg.veil_beams + 1, veiled.size)
    n = r.size
    for e, k in zip(veiled, length):
        near_left = exact[e] < exact[e + 1]
        near, far = (exact[e], exact[e + 1]) if near_left else (exact[e + 1], exact[e])
        step = 1 if near_left else -1
        start = e + 1 if near_left else e
        frac = np.sort(rng.uniform(0.05, 0.95, int(k)))
        for j in range(int(k)):
            b = start + step * j
            if b < 0 or b >= n or not hit[b] or abs(exact[b] - far) > cfg.mixed_edge_m:
                break  # the trail ends where the background ends
            r[b] = near + frac[j] * (far - near)


def encode_no_return(r: np.ndarray, cfg: SensorConfig, rng: np.random.Generator | None) -> np.ndarray:
    """Write every no-return (inf in `r`) with one of `cfg.no_return_codes`, drawn per beam with
    the configured shares. The default, inf only, returns `r` unchanged and draws nothing."""
    codes = {c: w for c, w in cfg.no_return_codes.items() if w > 0}
    if set(codes) == {"inf"}:
        return r
    none = np.flatnonzero(np.isinf(r))
    if not none.size:
        return r
    names = list(codes)
    if len(names) == 1:
        pick = np.zeros(none.size, np.intp)
    else:
        if rng is None:
            raise ValueError("encode_no_return: several codes need an rng")
        w = np.array([codes[c] for c in names], np.float64)
        pick = rng.choice(len(names), size=none.size, p=w / w.sum())
    out = r.copy()
    for j, name in enumerate(names):
        idx = none[pick == j]
        if not idx.size:
            continue
        if name == "inf":
            continue
        if name == "nan":
            out[idx] = np.nan
        elif name == "zero":
            out[idx] = 0.0
        elif name == "above_max":
            out[idx] = cfg.range_max + cfg.no_return_above_m
        else:  # below_min: small values in (0, range_min), as the Leigh laser writes them
            lo = 0.2 * cfg.range_min
            out[idx] = lo + (cfg.range_min - lo) * (rng.random(idx.size) if rng is not None else 0.5)
            if cfg.range_min <= 0.0:
                out[idx] = 0.0
    return out
