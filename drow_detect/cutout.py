"""DROW preprocessing: one depth-normalised window ("cutout") per beam, vectorised.

For the beam i at depth r the window spans the half angle ``atan(0.5 * l / r)`` on each side
(the public DROW code's choice; the exact chord angle would be ``2 * asin(l / (2 r))``), sampled at
n evenly spaced angles (first and last sample on the window's edges, increasing angle, so a
scanner with a negative increment yields the same windows as a mirrored-index one). Samples
outside the field of view and no-return beams read the padding depth. Values are clamped to
[r - H, r + H], centred by subtracting r and divided by H, giving [-1, 1].

Everything works in fractional beam-index space, ``u = i + dtheta / angle_increment``, so any beam
count, field of view and sign of the increment is handled and ``angle_min`` plays no part.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drow_detect.config import CutoutConfig
from drow_detect.scan import Scan


def fill_no_return(ranges: np.ndarray, padding_depth: float) -> np.ndarray:
    """Ranges as float64 with 0, negative, NaN and +-inf replaced by the padding depth."""
    r = np.asarray(ranges, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(r) & (r > 0.0)
    return np.where(ok, r, padding_depth)


def half_angle(depth: np.ndarray, window_width: float) -> np.ndarray:
    """Half the window's angle at `depth`: ``atan(0.5 * l / r)`` (public DROW code)."""
    return np.arctan(0.5 * window_width / depth)


def sample_indices(depth: np.ndarray, angle_increment: np.ndarray | float,
                   cfg: CutoutConfig) -> tuple[np.ndarray, np.ndarray]:
    """Fractional beam indices (..., N, n) of every window's samples, and the sample spacing
    in beams (..., N) (its absolute value; the bin width for area resampling)."""
    n_beams = depth.shape[-1]
    inc = np.asarray(angle_increment, dtype=np.float64)
    inc = inc.reshape(inc.shape + (1,) * (depth.ndim - inc.ndim))  # broadcast over beams
    beam = np.arange(n_beams, dtype=np.float64)
    n = cfg.n_samples
    if cfg.fixed_angular_window:
        offsets = (np.arange(n, dtype=np.float64) - n // 2)
        u = beam[:, None] + offsets * np.sign(inc)[..., None]
        u = np.broadcast_to(u, depth.shape + (n,))
        return u, np.ones(depth.shape)
    # Sample offsets in beams: alpha / inc * linspace(-1, 1, n), increasing angle.
    scale = half_angle(depth, cfg.window_width) / inc            # (..., N) beams per unit
    grid = np.linspace(-1.0, 1.0, n)
    u = beam[:, None] + scale[..., None] * grid
    spacing = np.abs(scale) * (2.0 / (n - 1))
    return u, spacing


@dataclass(frozen=True)
class _Samples:
    """Where the samples of every window fall, in fractional beam indices: set by the windows'
    centre depths alone, so a temporal input's channels share them."""

    u: np.ndarray          # (K, n) fractional beam indices, K = rows x beams
    spacing: np.ndarray    # (K,) sample spacing in beams (the bin width of area resampling)
    wide: np.ndarray       # (K,) bool: the window spans more beams than samples (area rows)
    depth: np.ndarray      # (K, 1) centre depth r of each window
    shape: tuple[int, ...]  # shape of the windows, (..., N, n)
    row_scan: np.ndarray   # (K,) which row of the ranges each window reads
    taps: tuple[np.ndarray, np.ndarray, np.ndarray]  # linear rows: beam index, fraction, outside


def _linear_taps(u: np.ndarray, n_beams: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left beam (truncated, clipped), fraction towards the next beam, and outside-the-view mask
    of fractional indices u."""
    idx = u.astype(np.intp)          # truncation; negative u are outside and masked
    np.clip(idx, 0, n_beams - 1, out=idx)
    frac = u - idx
    outside = u < 0.0
    outside |= u > n_beams - 1
    return idx, frac, outside


def _samples(depth: np.ndarray, angle_increment: float | np.ndarray,
             cfg: CutoutConfig) -> _Samples:
    """The sample positions of the windows centred at `depth` (N,) or (B, N) (filled)."""
    u, spacing = sample_indices(depth, angle_increment, cfg)
    shape = u.shape
    n_beams, n = depth.shape[-1], shape[-1]
    rows = u.size // (n_beams * n)
    u = u.reshape(-1, n)
    spacing = spacing.reshape(-1)
    if cfg.resampling == "area" and not cfg.fixed_angular_window:
        wide = spacing > 1.0
    else:
        wide = np.zeros(u.shape[0], dtype=bool)
    row_scan = np.repeat(np.arange(rows), n_beams)
    narrow = u if not wide.any() else u[~wide]
    return _Samples(u, spacing, wide, depth.reshape(-1, 1), shape, row_scan,
                    _linear_taps(narrow, n_beams))


def _gather_linear(f: np.ndarray, taps: tuple[np.ndarray, np.ndarray, np.ndarray],
                   row_scan: np.ndarray, pad: float) -> np.ndarray:
    """Linear interpolation of the scans `f` (B, N) at the taps of (K, n) fractional indices,
    row k sampling scan ``row_scan[k]``; padding outside [0, N - 1]."""
    n_beams = f.shape[-1]
    idx, frac, outside = taps
    # value at k and slope to k + 1 (the last beam's slope only ever gets weight 0)
    slope = np.zeros(f.shape)
    np.subtract(f[:, 1:], f[:, :-1], out=slope[:, :-1])
    flat = idx + (row_scan * n_beams)[:, None]
    out = np.take(slope.reshape(-1), flat)
    out *= frac
    out += np.take(f.reshape(-1), flat)
    out[outside] = pad
    return out


def _gather_area(f: np.ndarray, u: np.ndarray, width: np.ndarray, row_scan: np.ndarray,
                 pad: float) -> np.ndarray:
    """Mean of the piecewise-constant beams (beam k covers [k - 0.5, k + 0.5], padding beyond)
    over the bins [u - width/2, u + width/2] (u (K, n), width (K,)), from cumulative sums."""
    n_beams = f.shape[-1]
    csum = np.zeros((f.shape[0], n_beams + 1))
    np.cumsum(f, axis=-1, out=csum[:, 1:])
    c_flat, f_flat = csum.reshape(-1), f.reshape(-1)
    f_base = (row_scan * n_beams)[:, None]
    c_base = f_base + row_scan[:, None]             # rows of csum are N + 1 long
    half = 0.5 * width[:, None]

    def integral(x: np.ndarray) -> np.ndarray:
        # F(x) = integral from -0.5 to x of the beams; the padding beyond the field of view
        # is added by the caller.
        t = np.clip(x, -0.5, n_beams - 0.5)
        t += 0.5                                        # t in [0, N]
        k = t.astype(np.intp)
        np.minimum(k, n_beams - 1, out=k)
        t -= k                                          # fraction of beam k covered
        t *= np.take(f_flat, k + f_base)
        t += np.take(c_flat, k + c_base)
        return t

    lo, hi = u - half, u + half
    total = integral(hi)
    total -= integral(lo)
    # padding outside the field of view: lengths of [lo, hi] below -0.5 and above N - 0.5
    beyond = np.maximum(hi - (n_beams - 0.5), 0.0)
    beyond += np.maximum(-0.5 - lo, 0.0)
    beyond *= pad
    total += beyond
    total /= 2.0 * half
    return total


def _cut(f: np.ndarray, s: _Samples, cfg: CutoutConfig) -> np.ndarray:
    """Windows (..., N, n) float32 read from the filled ranges `f` (N,) or (B, N) at `s`."""
    pad = cfg.padding_depth
    f2 = f.reshape(-1, f.shape[-1])
    wide = s.wide
    if not wide.any():
        win = _gather_linear(f2, s.taps, s.row_scan, pad)
    elif wide.all():
        win = _gather_area(f2, s.u, s.spacing, s.row_scan, pad)
    else:
        win = np.empty(s.u.shape)
        narrow = ~wide
        win[narrow] = _gather_linear(f2, s.taps, s.row_scan[narrow], pad)
        win[wide] = _gather_area(f2, s.u[wide], s.spacing[wide], s.row_scan[wide], pad)
    out = np.empty(s.u.shape, dtype=np.float32)
    if cfg.raw:
        out[...] = win
        return out.reshape(s.shape)
    r = s.depth
    h = cfg.depth_clamp
    win -= r                      # clamping to [r - H, r + H] == clamping win - r to [-H, H]
    if cfg.clamp:
        np.clip(win, -h, h, out=win)
    if not cfg.centre:
        win += r
    np.multiply(win, 1.0 / h, out=out, casting="same_kind")
    return out.reshape(s.shape)


def cutout_windows(ranges: np.ndarray, angle_increment: float | np.ndarray,
                   cfg: CutoutConfig, depth: np.ndarray | None = None) -> np.ndarray:
    """Windows (..., N, n) float32 of ranges (N,) or (B, N), one increment per scan.

    No-return readings (0, NaN, inf) become the padding depth; pass `Scan.filled` ranges to also
    honour a scan's [range_min, range_max]. `depth` (same shape; default: `ranges`) gives each
    window's centre depth r, which sets its angles and its centring, while the samples are read
    from `ranges`: a temporal input cuts past scans at the current scan's windows.
    """
    f = fill_no_return(ranges, cfg.padding_depth)
    if f.ndim not in (1, 2) or f.shape[-1] == 0:
        raise ValueError(f"ranges must be (N,) or (B, N) with N > 0, got {f.shape}")
    d = f if depth is None else fill_no_return(depth, cfg.padding_depth)
    if d.shape != f.shape:
        raise ValueError(f"depth {d.shape} and ranges {f.shape} must have the same shape")
    return _cut(f, _samples(d, angle_increment, cfg), cfg)


def scan_cutouts(scan: Scan, cfg: CutoutConfig) -> np.ndarray:
    """Windows (N, n) of one scan (its out-of-range readings read as padding)."""
    return cutout_windows(scan.filled(cfg.padding_depth), scan.angle_increment, cfg)


def batch_cutouts(scans: Sequence[Scan], cfg: CutoutConfig) -> np.ndarray:
    """Windows (B, N, n) of scans with the same beam count (increments may differ)."""
    if not scans:
        raise ValueError("batch_cutouts needs at least one scan")
    n = scans[0].n_beams
    if any(s.n_beams != n for s in scans):
        raise ValueError(f"batch_cutouts needs equal beam counts, got {sorted({s.n_beams for s in scans})}")
    ranges = np.stack([s.filled(cfg.padding_depth) for s in scans])
    inc = np.array([s.angle_increment for s in scans])
    return cutout_windows(ranges, inc, cfg)


def temporal_windows(channels: np.ndarray, angle_increment: float | np.ndarray,
                     cfg: CutoutConfig) -> np.ndarray:
    """Windows (..., N, T, n) float32 of input ranges (T, N) or (B, T, N) (`ScanHistory`).

    Channel 0 is the current scan; every channel is cut at the current scan's windows (its
    depths set the angles and the centring), so a static world gives T equal windows. The
    sample positions are computed once and each channel is read in turn, scan by scan: arrays
    the size of one scan's windows stay in the allocator's cache instead of fresh pages.
    """
    c = np.asarray(channels, dtype=np.float64)
    if c.ndim not in (2, 3) or c.shape[-1] == 0 or c.shape[-2] == 0:
        raise ValueError(f"channels must be (T, N) or (B, T, N) with T, N > 0, got {c.shape}")
    single = c.ndim == 2
    c3 = fill_no_return(c[None] if single else c, cfg.padding_depth)
    b, t, n_beams = c3.shape
    inc = np.broadcast_to(np.asarray(angle_increment, dtype=np.float64), (b,))
    out = np.empty((b, n_beams, t, cfg.n_samples), dtype=np.float32)
    for i in range(b):
        s = _samples(c3[i, 0], inc[i], cfg)
        for k in range(t):
            out[i, :, k] = _cut(c3[i, k], s, cfg)
    return out[0] if single else out
