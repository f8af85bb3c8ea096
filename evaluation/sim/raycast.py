"""Vectorised 2D ray casting of circles and segments by z-buffer splatting.

Each primitive is first mapped to the interval of beam indices it can cover (a circle: its centre
bearing +- asin(r / d); a segment: the bearings of its end points); primitives out of range or out
of view are culled; the surviving (primitive, beam) pairs are expanded with `np.repeat`, the exact
ray distance is computed only for those pairs, and `np.minimum.at` keeps the nearest per beam.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BeamGeometry:
    """Beam layout of a laser: beam i at ``angle_min + i * increment`` (increment may be < 0)."""

    n: int
    angle_min: float
    increment: float
    range_max: float

    @property
    def angles(self) -> np.ndarray:
        return self.angle_min + np.arange(self.n) * self.increment

    @property
    def full_circle(self) -> bool:
        """True when the beams wrap around (a 360 deg scanner): beam indices are taken modulo n."""
        return abs(self.increment) * self.n >= 2 * math.pi - 1e-9


@dataclass(frozen=True)
class Hits:
    """Per beam: distance (inf: nothing hit), primitive index (-1: none) and |cos incidence|.

    Primitive indices count the circles first, then the segments.
    """

    dist: np.ndarray
    prim: np.ndarray
    cos_inc: np.ndarray


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _expand(lo: np.ndarray, hi: np.ndarray, geom: BeamGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(primitive, beam) pairs for integer beam intervals [lo, hi] (inclusive) per primitive."""
    if not geom.full_circle:
        lo = np.maximum(lo, 0)
        hi = np.minimum(hi, geom.n - 1)
    count = hi - lo + 1
    keep = np.flatnonzero(count > 0)
    if keep.size == 0:
        return np.zeros(0, np.intp), np.zeros(0, np.intp)
    count = count[keep]
    prim = np.repeat(keep, count)
    first = np.cumsum(count) - count
    beam = np.repeat(lo[keep] - first, count) + np.arange(int(count.sum()))
    if geom.full_circle:
        beam %= geom.n
    return prim, beam


def cast(geom: BeamGeometry, x: float, y: float, yaw: float,
         circles: np.ndarray, segments: np.ndarray,
         transmit_p: np.ndarray | None = None,
         rng: np.random.Generator | None = None) -> Hits:
    """Cast the beams of a laser at world pose (x, y, yaw) against circles (k, 3: cx, cy, r)
    and segments (m, 4: x0, y0, x1, y1).

    `transmit_p` (k + m,) gives per primitive the probability that a beam passes through it
    (sampled independently per beam with `rng`), which makes glass and spokes see-through.
    """
    n = geom.n
    inc = geom.increment
    centre = geom.angle_min + 0.5 * (n - 1) * inc  # bearing of the middle of the fan
    mid = 0.5 * (n - 1)
    ainc = abs(inc)
    beam_ang = yaw + geom.angle_min + np.arange(n) * inc
    ucos, usin = np.cos(beam_ang), np.sin(beam_ang)
    k = len(circles)

    # -- circles: bearing interval centre +- asin(r / d)
    cx = circles[:, 0] - x
    cy = circles[:, 1] - y
    cr = circles[:, 2]
    d2 = cx * cx + cy * cy
    d = np.sqrt(d2)
    ok = (d > cr) & (d - cr < geom.range_max)
    f = _wrap(np.arctan2(cy, cx) - yaw - centre) / inc + mid
    half = np.arcsin(np.clip(cr / np.where(ok, d, np.inf), 0.0, 1.0)) / ainc
    lo = np.where(ok, np.ceil(f - half), 1).astype(np.intp)
    hi = np.where(ok, np.floor(f + half), 0).astype(np.intp)
    pc, bc = _expand(lo, hi, geom)
    ux, uy = ucos[bc], usin[bc]
    px, py = cx[pc], cy[pc]
    t = px * ux + py * uy
    disc = t * t - (d2[pc] - cr[pc] ** 2)
    hit = (disc >= 0.0) & (t > 0.0)
    dc = t - np.sqrt(np.maximum(disc, 0.0))
    # |cos incidence| = |u . (hit - c)| / r with hit - c = dc u - p
    cosc = np.abs(dc - t) / np.maximum(cr[pc], 1e-12)
    pc, bc, dc, cosc = pc[hit], bc[hit], dc[hit], cosc[hit]

    # -- segments: bearing interval between the end points (the shorter arc)
    sx0 = segments[:, 0] - x
    sy0 = segments[:, 1] - y
    ex = segments[:, 2] - segments[:, 0]
    ey = segments[:, 3] - segments[:, 1]
    el2 = ex * ex + ey * ey
    proj = np.clip(-(sx0 * ex + sy0 * ey) / np.maximum(el2, 1e-18), 0.0, 1.0)
    near = np.hypot(sx0 + proj * ex, sy0 + proj * ey)
    ok = near < geom.range_max
    b0 = _wrap(np.arctan2(sy0, sx0) - yaw - centre)
    b1 = b0 + _wrap(np.arctan2(sy0 + ey, sx0 + ex) - np.arctan2(sy0, sx0))
    f0, f1 = b0 / inc + mid, b1 / inc + mid
    lo = np.where(ok, np.ceil(np.minimum(f0, f1)), 1).astype(np.intp)
    hi = np.where(ok, np.floor(np.maximum(f0, f1)), 0).astype(np.intp)
    ps, bs = _expand(lo, hi, geom)
    ux, uy = ucos[bs], usin[bs]
    wx, wy, qx, qy = sx0[ps], sy0[ps], ex[ps], ey[ps]
    den = ux * qy - uy * qx
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / den
        s = (wx * qy - wy * qx) * inv
        q = (wx * uy - wy * ux) * inv
    hit = (np.abs(den) > 1e-12) & (s > 0.0) & (q >= 0.0) & (q <= 1.0)
    coss = np.abs(den) / np.sqrt(np.maximum(el2[ps], 1e-18))
    ps, bs, ds, coss = ps[hit] + k, bs[hit], s[hit], coss[hit]

    prim = np.concatenate([pc, ps])
    beam = np.concatenate([bc, bs])
    dist = np.concatenate([dc, ds])
    cosi = np.concatenate([cosc, coss])
    if transmit_p is not None and prim.size:
        tp = transmit_p[prim]
        see_through = np.flatnonzero(tp > 0.0)
        if see_through.size:
            if rng is None:
                raise ValueError("cast: transmit_p needs an rng")
            passed = see_through[rng.random(see_through.size) < tp[see_through]]
            if passed.size:
                keep = np.ones(prim.size, bool)
                keep[passed] = False
                prim, beam, dist, cosi = prim[keep], beam[keep], dist[keep], cosi[keep]

    zbuf = np.full(n, np.inf)
    np.minimum.at(zbuf, beam, dist)
    win = dist == zbuf[beam]
    hit_prim = np.full(n, -1, np.intp)
    hit_cos = np.ones(n)
    hit_prim[beam[win]] = prim[win]
    hit_cos[beam[win]] = cosi[win]
    keep = zbuf <= geom.range_max
    zbuf[~keep] = np.inf
    hit_prim[~keep] = -1
    return Hits(zbuf, hit_prim, hit_cos)
