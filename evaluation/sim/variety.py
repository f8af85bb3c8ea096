"""Per-recording sensor variety: draw one recording's `SensorConfig` from `variety.sensor`.

Every recording draws the same number of values in the same order from its own `variety` stream
(one uniform number per key, whether the key is set or not), so one key's draw never depends on
which other keys are set, and the areas, agents and robot paths (other streams) never depend on
any of it. With nothing set the recording uses `sensor` unchanged and nothing is drawn.

Beam layout: |increment| and field of view are drawn; n_beams = round(fov / |increment|) + 1
(a full circle: round(360 / |increment|) beams, no beam twice); the fan is centred straight ahead;
a negative increment (as the MiR's SICK scanners publish) starts the fan on the left.
"""

from __future__ import annotations

import json
import math

import numpy as np

from evaluation.sim.config import NO_RETURN_CODES, SensorConfig, SensorVarietyConfig

_RANGED = ("increment_deg", "fov_deg", "range_max", "noise_a", "noise_b", "dropout_p",
           "mixed_pixel_p", "veil_p", "mount_height", "edge_mask_deg", "no_return_above_m")
"""Keys with a [lo, hi] range, in draw order (append only)."""


def beam_layout(increment_deg: float, fov_deg: float, negative: bool) -> tuple[int, float, float]:
    """(n_beams, angle_min_deg, angle_increment_deg) of a fan centred straight ahead."""
    inc = abs(increment_deg)
    if fov_deg >= 360.0 - 0.5 * inc:  # a full circle: the last beam does not repeat the first
        n = int(round(360.0 / inc))
        inc = 360.0 / n
    else:
        n = int(round(fov_deg / inc)) + 1
    half = 0.5 * (n - 1) * inc
    return (n, half, -inc) if negative else (n, -half, inc)


def draw_sensor(base: SensorConfig, var: SensorVarietyConfig, rng: np.random.Generator) -> SensorConfig:
    """The sensor of one recording: `base` with the variety's ranges drawn (see module doc)."""
    if not var.enabled:
        return base
    u = {key: float(rng.random()) for key in _RANGED}
    u_neg, u_mask, u_code, u_code2, u_share = (float(x) for x in rng.random(5))
    upd: dict = {}

    def pick(key: str) -> float | None:
        lo_hi = getattr(var, key)
        return None if lo_hi is None else lo_hi[0] + u[key] * (lo_hi[1] - lo_hi[0])

    for key in ("range_max", "noise_a", "noise_b", "dropout_p", "mixed_pixel_p", "veil_p",
                "mount_height", "no_return_above_m"):
        v = pick(key)
        if v is not None:
            upd[key] = v
    if var.changes_geometry is not None:
        inc = pick("increment_deg")
        inc = abs(base.angle_increment_deg) if inc is None else inc
        fov = pick("fov_deg")
        fov = abs(base.angle_increment_deg) * (base.n_beams - 1) if fov is None else fov
        negative = u_neg < var.negative_increment_p
        n, amin, ainc = beam_layout(inc, fov, negative)
        upd.update(n_beams=n, angle_min_deg=amin, angle_increment_deg=ainc)
    if var.edge_mask_deg is not None:
        upd["edge_mask_deg"] = pick("edge_mask_deg") if u_mask < var.edge_mask_p else 0.0
    if var.no_return_codes is not None:
        names = [c for c in NO_RETURN_CODES if var.no_return_codes.get(c, 0.0) > 0]
        w = np.array([var.no_return_codes[c] for c in names])
        cdf = np.cumsum(w / w.sum())
        main = names[min(int(np.searchsorted(cdf, u_code, side="right")), len(names) - 1)]
        second = names[min(int(np.searchsorted(cdf, u_code2, side="right")), len(names) - 1)]
        lo, hi = var.no_return_secondary_share
        share = lo + u_share * (hi - lo)
        codes = {main: 1.0} if second == main or share <= 0 else {main: 1.0 - share, second: share}
        upd["no_return_codes"] = codes
    if "range_max" in upd:
        upd["range_max"] = max(upd["range_max"], base.range_min + 0.1)
    data = {**json.loads(base.model_dump_json()), **upd}
    return SensorConfig.model_validate_json(json.dumps(data), strict=True)


def fov_deg(s: SensorConfig) -> float:
    """Field of view covered by the beams (degrees; a full circle: 360)."""
    span = abs(s.angle_increment_deg) * s.n_beams
    return 360.0 if span >= 360.0 - 1e-6 else abs(s.angle_increment_deg) * (s.n_beams - 1)


def is_drow_geometry(s: SensorConfig) -> bool:
    return s.n_beams == 450 and math.isclose(s.angle_min_deg, -112.25) and \
        math.isclose(s.angle_increment_deg, 0.5)
