"""The measurement model: noise growing with range, no-returns, mixed pixels."""

import math

import numpy as np

from evaluation.sim.config import MATERIAL_NAMES, SensorConfig
from evaluation.sim.raycast import Hits
from evaluation.sim.sensor import material_tables, measure, noise_sigma


def _hits(dist, prim=0, cos_inc=1.0):
    dist = np.asarray(dist, dtype=np.float64)
    return Hits(dist, np.where(np.isfinite(dist), prim, -1), np.full(dist.size, cos_inc))


def test_noise_grows_with_range():
    cfg = SensorConfig(dropout_p=0.0, mixed_pixel_p=0.0)
    no_ret, _ = material_tables(cfg)
    rng = np.random.default_rng(1)
    mat = np.zeros(1, np.intp)
    errs = {}
    for r in (1.0, 5.0, 15.0):
        samples = np.concatenate([measure(_hits(np.full(450, r)), mat, no_ret, cfg, rng) - r
                                  for _ in range(20)])
        errs[r] = samples.std()
        assert abs(samples.mean()) < 4 * noise_sigma(np.array(r), cfg) / math.sqrt(samples.size)
        assert abs(errs[r] / noise_sigma(np.array(r), cfg) - 1.0) < 0.05
    assert errs[1.0] < errs[5.0] < errs[15.0]
    assert errs[15.0] > 2.5 * errs[1.0]


def test_materials_and_grazing_drop_returns():
    cfg = SensorConfig(mixed_pixel_p=0.0)
    no_ret, _ = material_tables(cfg)
    rng = np.random.default_rng(2)
    n = 20000
    matte = np.array([MATERIAL_NAMES.index("matte")])
    dark = np.array([MATERIAL_NAMES.index("dark")])
    r = measure(_hits(np.full(n, 3.0)), matte, no_ret, cfg, rng)
    assert np.isinf(r).mean() < 0.01
    r = measure(_hits(np.full(n, 3.0)), dark, no_ret, cfg, rng)
    assert abs(np.isinf(r).mean() - cfg.materials.dark.no_return_p) < 0.02
    r = measure(_hits(np.full(n, 3.0), cos_inc=0.05), matte, no_ret, cfg, rng)
    assert abs(np.isinf(r).mean() - cfg.grazing_p) < 0.02


def test_beyond_range_and_nothing_hit_are_no_return():
    cfg = SensorConfig()
    no_ret, _ = material_tables(cfg)
    r = measure(_hits([2.0, np.inf, 31.0, 0.001]), np.zeros(1, np.intp), no_ret,
                SensorConfig(dropout_p=0.0, mixed_pixel_p=0.0, noise_a=0.0, noise_b=0.0),
                np.random.default_rng(0))
    assert r[0] == 2.0 and np.isinf(r[1:]).all()


def test_mixed_pixels_lie_between_the_depths():
    cfg = SensorConfig(mixed_pixel_p=1.0, dropout_p=0.0, noise_a=0.0, noise_b=0.0)
    no_ret, _ = material_tables(cfg)
    d = np.r_[np.full(10, 2.0), np.full(10, 6.0)]
    r = measure(_hits(d), np.zeros(1, np.intp), no_ret, cfg, np.random.default_rng(3))
    changed = np.flatnonzero(r != d)
    assert changed.size == 1 and changed[0] in (9, 10)
    assert 2.0 < r[changed[0]] < 6.0
