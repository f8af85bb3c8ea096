import math

import numpy as np
import pytest

from drow_detect.config import CutoutConfig
from drow_detect.cutout import batch_cutouts, cutout_windows, scan_cutouts, temporal_windows
from drow_detect.scan import Scan

CFG = CutoutConfig()
INC = math.radians(0.5)


def fine_scan(ranges_of_angle, n=1201, inc=math.radians(0.1)) -> Scan:
    angles = (np.arange(n) - n // 2) * inc
    return Scan(ranges_of_angle(angles), -(n // 2) * inc, inc, 0.01, 29.95)


def brute_force(scan: Scan, cfg: CutoutConfig, read: np.ndarray | None = None) -> np.ndarray:
    """Per-beam, per-sample loop written from the definition (independent of the vectorised code).

    The windows sit at `scan`'s depths; their samples are read from `read` (ranges of another
    scan on the same beams, as a temporal input's past channels), by default from `scan` itself.
    """
    r_of = scan.filled(cfg.padding_depth)
    f = r_of if read is None else Scan(read, scan.angle_min, scan.angle_increment, scan.range_min,
                                        scan.range_max).filled(cfg.padding_depth)
    n_beams, n = scan.n_beams, cfg.n_samples
    out = np.zeros((n_beams, n))
    for i in range(n_beams):
        r, phi = r_of[i], scan.angles[i]
        alpha = math.atan(0.5 * cfg.window_width / r)
        spacing = 2 * alpha / (n - 1) / abs(scan.angle_increment)
        for j in range(n):
            theta = phi - alpha + j * 2 * alpha / (n - 1)
            u = (theta - scan.angle_min) / scan.angle_increment
            if cfg.resampling == "area" and spacing > 1:
                lo, hi = u - spacing / 2, u + spacing / 2
                total = 0.0
                for k in range(n_beams):
                    overlap = max(0.0, min(hi, k + 0.5) - max(lo, k - 0.5))
                    total += overlap * f[k]
                total += cfg.padding_depth * (max(0.0, -0.5 - lo) + max(0.0, hi - (n_beams - 0.5)))
                v = total / spacing
            elif u < 0 or u > n_beams - 1:
                v = cfg.padding_depth
            else:
                k = min(int(math.floor(u)), n_beams - 2)
                t = u - k
                v = (1 - t) * f[k] + t * f[k + 1]
            v = min(max(v, r - cfg.depth_clamp), r + cfg.depth_clamp)
            out[i, j] = (v - r) / cfg.depth_clamp
    return out


def random_scan(seed: int, n: int = 70, inc: float = -math.radians(1.0)) -> Scan:
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.3, 8.0, n)
    r[rng.choice(n, 8, replace=False)] = [np.nan, np.inf, -np.inf, 0.0, 0.005, 40.0, np.nan, 0.0]
    return Scan(r, math.radians(30.0), inc, 0.01, 29.95)


@pytest.mark.parametrize("mode", ["linear", "area"])
@pytest.mark.parametrize("inc_deg", [-1.0, 0.7])
def test_vectorised_equals_brute_force(mode, inc_deg):
    cfg = CutoutConfig(resampling=mode)
    scan = random_scan(1, inc=math.radians(inc_deg))
    got = scan_cutouts(scan, cfg)
    assert got.shape == (scan.n_beams, 48) and got.dtype == np.float32
    np.testing.assert_allclose(got, brute_force(scan, cfg), atol=2e-5)
    if mode == "area":  # close beams really took the area path and differ from linear
        lin = scan_cutouts(scan, CutoutConfig())
        assert np.abs(got - lin).max() > 0.05


@pytest.mark.parametrize("mode", ["linear", "area"])
def test_temporal_channels_equal_brute_force_at_the_current_windows(mode):
    cfg = CutoutConfig(resampling=mode)
    scans = [random_scan(2, inc=math.radians(-1.0)), random_scan(3, inc=math.radians(0.7))]
    rng = np.random.default_rng(4)
    channels = []
    for scan in scans:
        # past channels as `ScanHistory` gives them: returns within range, no-returns NaN
        now = scan.filled(cfg.padding_depth)
        past = [np.clip(now + rng.normal(0.0, 0.3, scan.n_beams), 0.2, 29.0) for _ in range(2)]
        past[1][rng.choice(scan.n_beams, 6, replace=False)] = np.nan     # re-projection holes
        channels.append(np.stack([now, *past]))
    got = temporal_windows(np.stack(channels), np.array([s.angle_increment for s in scans]), cfg)
    assert got.shape == (2, scans[0].n_beams, 3, 48) and got.dtype == np.float32
    for b, scan in enumerate(scans):
        for k in range(3):
            np.testing.assert_allclose(got[b, :, k], brute_force(scan, cfg, channels[b][k]),
                                       atol=2e-5, err_msg=f"scan {b}, channel {k}")
        one = temporal_windows(channels[b], scan.angle_increment, cfg)
        np.testing.assert_array_equal(one, got[b])


def test_constant_depth_and_perpendicular_wall_are_flat():
    circle = fine_scan(lambda a: np.full_like(a, 4.0))
    w = scan_cutouts(circle, CFG)
    assert np.abs(w[300:900]).max() < 1e-6
    d = 5.0
    wall = fine_scan(lambda a: d / np.cos(a))
    w = scan_cutouts(wall, CFG)[600]  # the beam perpendicular to the wall
    bound = (math.hypot(d, 0.83) - d) / CFG.depth_clamp
    assert np.abs(w).max() <= bound + 1e-4 and w.min() >= -1e-6
    np.testing.assert_allclose(w, w[::-1], atol=1e-4)  # symmetric
    assert abs(w[24]) < 1e-4


def test_step_edge_clamps_to_plus_minus_one():
    # near surface (3 m) right of the step at 0 deg, far (6 m) left of it
    scan = fine_scan(lambda a: np.where(a < 0.0, 3.0, 6.0))
    w = scan_cutouts(scan, CFG)
    near = w[590]        # 1 deg right of the step, at 3 m: the left half sees +3 m -> +1
    assert near[0] == pytest.approx(0.0, abs=1e-6) and near[-1] == pytest.approx(1.0)
    far = w[610]         # on the far side: the right part sees -3 m -> -1
    assert far[0] == pytest.approx(-1.0) and far[-1] == pytest.approx(0.0, abs=1e-6)
    assert w.min() >= -1.0 and w.max() <= 1.0


@pytest.mark.parametrize("mode", ["linear", "area"])
def test_same_width_same_shape_near_and_far(mode):
    cfg = CutoutConfig(resampling=mode)

    def blob(d):
        half = math.atan(0.25 / d)  # a 0.5 m wide object at depth d, background 3 m behind
        return fine_scan(lambda a: np.where(np.abs(a) < half, d, d + 3.0), n=2401,
                         inc=math.radians(0.05))
    near = scan_cutouts(blob(2.0), cfg)[1200]
    far = scan_cutouts(blob(6.0), cfg)[1200]
    assert near.min() == pytest.approx(0.0, abs=1e-6) and near.max() == pytest.approx(1.0)
    assert np.sum(np.abs(near - far) > 0.5) <= 2
    assert np.abs(near - far).mean() < 0.05


def test_no_return_and_out_of_view_read_padding():
    r = np.full(450, 2.0)
    r[200:206] = [np.nan, np.inf, 0.0, -1.0, 35.0, 0.001]
    scan = Scan(r, -math.radians(112.25), INC, 0.01, 29.95)
    w = scan_cutouts(scan, CFG)
    # window of beam 190 at 2 m covers beams 200..205 (padding 29.99) -> clamped to +1
    alpha = math.atan(0.83 / 2.0)
    j = np.linspace(-alpha, alpha, 48) / INC + 190
    inside = (j >= 200) & (j <= 205)
    assert inside.any() and np.all(w[190][inside] == 1.0)
    # first beam: the right half of its window lies outside the field of view
    assert np.all(w[0][:20] == 1.0) and np.all(np.abs(w[0][25:]) < 1e-6)
    # the no-return beams themselves are windows at the padding depth
    assert np.all(np.isfinite(w))
    assert w[200].min() == -1.0


def test_batch_equals_per_scan_any_geometry():
    scans = [random_scan(s, inc=math.radians(i)) for s, i in ((2, 1.0), (3, -0.5), (4, 0.25))]
    for mode in ("linear", "area"):
        cfg = CutoutConfig(resampling=mode)
        batch = batch_cutouts(scans, cfg)
        assert batch.shape == (3, 70, 48)
        for b, s in zip(batch, scans):
            np.testing.assert_array_equal(b, scan_cutouts(s, cfg))
    with pytest.raises(ValueError, match="equal beam counts"):
        batch_cutouts([scans[0], random_scan(5, n=30)], CFG)


def test_negative_increment_mirrors_index_order():
    scan = random_scan(6, inc=math.radians(0.5))
    flipped = Scan(scan.ranges[::-1], scan.angle_max, -scan.angle_increment, 0.01, 29.95)
    for mode in ("linear", "area"):
        cfg = CutoutConfig(resampling=mode)
        np.testing.assert_allclose(scan_cutouts(flipped, cfg)[::-1], scan_cutouts(scan, cfg),
                                   atol=1e-6)


def test_ablations():
    scan = random_scan(7, inc=math.radians(0.5))
    f = scan.filled(CFG.padding_depth)
    # fixed angular window: beams i - 24 .. i + 23 in increasing angle, no resampling
    w = scan_cutouts(scan, CutoutConfig(fixed_angular_window=True))
    i = 35
    expect = np.clip(f[i - 24:i + 24], f[i] - 1, f[i] + 1) - f[i]
    np.testing.assert_allclose(w[i], expect, atol=1e-5)
    np.testing.assert_allclose(w[0][:24], min(CFG.padding_depth - f[0], 1.0), atol=1e-5)
    # raw: the resampled depths themselves
    raw = scan_cutouts(scan, CutoutConfig(raw=True))
    lin = scan_cutouts(scan, CFG)
    assert raw.max() > 20
    np.testing.assert_allclose(np.clip(raw, f[:, None] - 1, f[:, None] + 1) - f[:, None], lin,
                               atol=1e-5)
    # no clamp: unbounded centred values; no centring: clamped values around r / H
    nc = scan_cutouts(scan, CutoutConfig(clamp=False))
    np.testing.assert_allclose(nc, raw - f[:, None], atol=2e-5)
    ncen = scan_cutouts(scan, CutoutConfig(centre=False, depth_clamp=2.0))
    np.testing.assert_allclose(
        ncen, np.clip(raw, f[:, None] - 2, f[:, None] + 2) / 2.0, atol=2e-5)


def test_raw_ranges_array_and_single_beam():
    w = cutout_windows(np.array([np.nan, 3.0, 0.0]), 0.01, CFG)
    assert w.shape == (3, 48) and np.all(np.isfinite(w))
    one = cutout_windows(np.array([2.0]), 0.01, CFG)
    assert one[0, 24] == 1.0 and one[0, 0] == 1.0 and np.all(one >= 0)
