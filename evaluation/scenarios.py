"""Synthetic scenarios for tests and benchmarks: ground truth plus noisy, lossy, cluttered detections.

Every scenario is a pure function of its seed. The laser sits at the origin; an object is
hidden (never detected) while a nearer object covers its bearing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drow_track.config import DEFAULT_CLASSES
from drow_track.types import Detection

OBJECT_RADIUS = 0.3  # m, for occlusion


@dataclass(frozen=True)
class Scenario:
    """Stamps (T,), true positions (K, T, 2) (NaN where absent), object classes, detections per scan."""

    name: str
    stamps: np.ndarray
    truth: np.ndarray
    classes: tuple[str, ...]
    scans: list[list[Detection]]
    clutter_density: float  # false alarms per m^2 per scan actually used


def _line(t: np.ndarray, p0, v) -> np.ndarray:
    return np.asarray(p0, float) + t[:, None] * np.asarray(v, float)


def _turn(t: np.ndarray, p0, speed: float, heading: float, omega: float) -> np.ndarray:
    th = heading + omega * t
    x = p0[0] + speed / omega * (np.sin(th) - np.sin(heading))
    y = p0[1] - speed / omega * (np.cos(th) - np.cos(heading))
    return np.stack([x, y], axis=1)


def _stop_and_go(t: np.ndarray, p0, v, t_stop: float, t_go: float) -> np.ndarray:
    moving = np.clip(t, None, t_stop) + np.clip(t - t_go, 0.0, None)
    return _line(moving, p0, v)


def _paths(name: str, t: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    if name == "straight":
        return [_line(t, (2.0, -3.0), (0.3, 1.0))]
    if name == "turning":
        return [_turn(t, (4.0, -2.0), 1.0, 1.2, 0.4)]
    if name == "stop_and_go":
        return [_stop_and_go(t, (3.0, -3.0), (0.0, 1.2), 2.0, 4.0)]
    if name == "stationary":
        return [_line(t, (3.5, 1.0), (0.0, 0.0))]
    if name == "crossing":  # two people cross at (5, 0) at mid-run, at right angles
        tm = t[-1] / 2
        return [_line(t - tm, (5.0, 0.0), (0.9, 0.9)), _line(t - tm, (5.0, 0.0), (0.9, -0.9))]
    if name == "side_by_side":
        return [_line(t, (2.0, -1.5), (1.0, 0.0)), _line(t, (2.0, -0.8), (1.0, 0.0))]
    if name == "occlusion":  # A walks behind a standing B; hidden about a second
        return [_line(t - t[-1] / 2, (5.5, 0.0), (0.0, 1.2)), _line(t, (4.0, 0.0), (0.0, 0.0))]
    raise ValueError(f"unknown scenario '{name}'")


SCENARIOS = ("straight", "turning", "stop_and_go", "stationary", "crossing", "side_by_side", "occlusion")


def _visible(pos: np.ndarray) -> np.ndarray:
    """(K, T) whether each object is seen, i.e. not behind a nearer object's angular width."""
    r = np.linalg.norm(pos, axis=-1)
    a = np.arctan2(pos[..., 1], pos[..., 0])
    K = len(pos)
    vis = np.isfinite(r)
    for i in range(K):
        for j in range(K):
            if i == j:
                continue
            da = np.abs((a[i] - a[j] + np.pi) % (2 * np.pi) - np.pi)
            with np.errstate(invalid="ignore"):
                hidden = (r[j] < r[i]) & (da < np.arcsin(np.minimum(1.0, 1.5 * OBJECT_RADIUS / r[j])))
            vis[i] &= ~hidden
    return vis


def _probs(rng: np.random.Generator, cls: str | None, names: tuple[str, ...]) -> dict[str, float]:
    raw = rng.dirichlet(np.ones(len(names)) * 0.7)
    if cls is not None:
        raw = 0.4 * raw
        raw[names.index(cls)] += 0.6
    raw *= rng.uniform(0.8, 1.0)  # the rest is background
    return {n: float(p) for n, p in zip(names, raw)}


def simulate(
    paths: list[np.ndarray],
    stamps: np.ndarray,
    rng: np.random.Generator,
    classes: list[str],
    name: str = "custom",
    p_d: float = 0.9,
    noise: float = 0.08,
    clutter: float = 3.0,
    margin: float = 3.0,
    names: tuple[str, ...] = DEFAULT_CLASSES,
    occlusion: bool = True,
) -> Scenario:
    """Detections drawn from true paths (K of (T, 2)): noise, misses, occlusion, Poisson clutter."""
    pos = np.stack(paths)
    vis = _visible(pos) if occlusion else np.isfinite(pos[..., 0])
    lo = np.nanmin(pos.reshape(-1, 2), axis=0) - margin
    hi = np.nanmax(pos.reshape(-1, 2), axis=0) + margin
    area = float(np.prod(hi - lo))
    scans: list[list[Detection]] = []
    for k in range(len(stamps)):
        dets = []
        for i in range(len(pos)):
            if vis[i, k] and rng.random() < p_d:
                x, y = pos[i, k] + rng.normal(0.0, noise, 2)
                pr = _probs(rng, classes[i], names)
                dets.append(Detection(float(x), float(y), float(rng.uniform(0.6, 1.0)), pr,
                                      max(pr, key=pr.__getitem__)))
        for _ in range(rng.poisson(clutter)):
            x, y = rng.uniform(lo, hi)
            pr = _probs(rng, None, names)
            dets.append(Detection(float(x), float(y), float(rng.uniform(0.3, 0.9)), pr,
                                  max(pr, key=pr.__getitem__)))
        order = rng.permutation(len(dets))
        scans.append([dets[i] for i in order])
    return Scenario(name, stamps, pos, tuple(classes), scans, clutter / area)


def make_stamps(duration: float, rate: float, drop: float, rng: np.random.Generator) -> np.ndarray:
    """Scan stamps at `rate` Hz with jitter, a fraction `drop` of scans dropped."""
    t = np.arange(0.0, duration, 1.0 / rate)
    t = t + rng.normal(0.0, 0.002, len(t))
    t[0] = 0.0
    keep = rng.random(len(t)) >= drop
    keep[0] = True
    return np.sort(t[keep])


def scenario(
    name: str,
    seed: int = 0,
    duration: float = 8.0,
    rate: float = 13.0,
    p_d: float = 0.9,
    noise: float = 0.08,
    clutter: float = 3.0,
    drop: float = 0.05,
) -> Scenario:
    """One of SCENARIOS with fixed seed; `clutter` is the mean number of false alarms per scan."""
    rng = np.random.default_rng(seed)
    stamps = make_stamps(duration, rate, drop, rng)
    paths = _paths(name, stamps, rng)
    cls = [DEFAULT_CLASSES[(i + seed) % len(DEFAULT_CLASSES)] for i in range(len(paths))]
    return simulate(paths, stamps, rng, cls, name, p_d, noise, clutter)


def many_targets(
    n: int, seed: int = 0, clutter: float = 20.0, duration: float = 4.0, rate: float = 13.0,
    spacing: float = 4.0,
) -> Scenario:
    """n well-separated walkers (one per `spacing` grid cell, random headings) plus clutter."""
    rng = np.random.default_rng(seed)
    stamps = make_stamps(duration, rate, 0.0, rng)
    side = int(np.ceil(np.sqrt(n)))
    paths: list[np.ndarray] = []
    for i in range(n):
        c = np.array([i % side, i // side], float) * spacing + 2.0
        heading = rng.uniform(0, 2 * np.pi)
        v = 0.4 * np.array([np.cos(heading), np.sin(heading)])
        paths.append(_line(stamps - duration / 2, c, v))
    cls = [DEFAULT_CLASSES[i % 3] for i in range(n)]
    return simulate(paths, stamps, rng, cls, f"many_{n}", clutter=clutter, margin=2.0,
                    occlusion=False)

