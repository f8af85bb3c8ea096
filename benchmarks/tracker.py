"""Median milliseconds per tracker step at 5, 10, 20, 40 well-separated targets, 20 clutter per scan,
and in dense clutter (200 detections per scan inside a 2 x 2 m square).

python benchmarks/tracker.py [--json] [--repeats R]. Targets: <= 3 ms per step at 20 targets on
2 cores, cost growing about linearly with the number of targets; in the dense case, the 99th
percentile below 30 ms per step (the size caps send its clusters to GNN: `Tracker.degraded_clusters`).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from drow_track.config import TrackerConfig
from evaluation.scenarios import many_targets
from drow_track.tracker import Tracker
from drow_track.types import Detection

TARGETS = (5, 10, 20, 40)
TARGET_MS_AT_20 = 3.0
DENSE = (200, 2.0, 30)  # detections per scan, side of their square (m), scans per run
TARGET_P99_MS_DENSE = 30.0


def time_steps(cfg: TrackerConfig, n: int, repeats: int) -> float:
    """Median ms per step over `repeats` runs of a scenario (after a warm-up of 10 scans)."""
    sc = many_targets(n, seed=n, clutter=20.0)
    per_step = []
    for _ in range(repeats):
        tr = Tracker(cfg)
        for k, (t, d) in enumerate(zip(sc.stamps, sc.scans)):
            t0 = time.perf_counter()
            tr.step(t, d)
            if k >= 10:
                per_step.append(time.perf_counter() - t0)
    return float(np.median(per_step) * 1e3)


def dense_scans(seed: int) -> list[list[Detection]]:
    """DENSE[0] uniform random detections per scan in a DENSE[1] m square, DENSE[2] scans."""
    n, side, scans = DENSE
    rng = np.random.default_rng(seed)
    return [[Detection(float(x), float(y), float(s), {"person": float(p)})
             for (x, y), s, p in zip(rng.uniform(0, side, (n, 2)), rng.uniform(0.3, 1, n), rng.random(n))]
            for _ in range(scans)]


def time_dense(cfg: TrackerConfig, repeats: int) -> dict[str, float]:
    """Median and 99th-percentile ms per step over `repeats` dense runs (every step counts)."""
    per_step, degraded = [], 0
    for r in range(repeats):
        tr = Tracker(cfg)
        for k, d in enumerate(dense_scans(seed=r)):
            t0 = time.perf_counter()
            tr.step(k / 13.0, d)
            per_step.append(time.perf_counter() - t0)
        degraded += tr.degraded_clusters
    ms = np.array(per_step) * 1e3
    return {"median": float(np.median(ms)), "p99": float(np.percentile(ms, 99)),
            "degraded_per_scan": degraded / len(ms)}


def table(res: dict[str, dict[str, float]]) -> str:
    """Targets x {MHT, GNN}: median ms per step and its ratio to the smallest case's cost.

    The dense row gives the median over the dense runs, its ratio to the same baseline
    (5 targets, this run), and its 99th percentile.
    """
    labels = list(res)
    ratio = f"x{TARGETS[0]}"
    head = f"{'targets':>7} | " + " | ".join(f"{lab.upper() + ' ms':>8}  {ratio:>5}" for lab in labels)
    lines = [head, "-" * len(head)]
    for n in TARGETS:
        cells = []
        for lab in labels:
            ms, base = res[lab][str(n)], res[lab][str(TARGETS[0])]
            cells.append(f"{ms:8.2f}  {ms / base:5.2f}")
        lines.append(f"{n:>7} | " + " | ".join(cells))
    if all("dense_median" in res[lab] for lab in labels):
        cells = [f"{res[lab]['dense_median']:8.2f}  {res[lab]['dense_median'] / res[lab][str(TARGETS[0])]:5.2f}"
                 for lab in labels]
        lines.append(f"{'dense':>7} | " + " | ".join(cells))
        p99 = ", ".join(f"{lab.upper()} {res[lab]['dense_p99']:.2f} ms" for lab in labels)
        deg = ", ".join(f"{lab.upper()} {res[lab]['dense_degraded_per_scan']:.2f}" for lab in labels)
        lines.append(f"dense: {DENSE[0]} detections per scan in {DENSE[1]:g} x {DENSE[1]:g} m; "
                     f"p99 {p99}; GNN-degraded clusters per scan {deg}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true",
                    help='print only {"mht": {"5": ms, ..., "dense_median": ms, "dense_p99": ms, '
                         '"dense_degraded_per_scan": n}, "gnn": {...}}')
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cfg = TrackerConfig()
    res: dict[str, dict[str, float]] = {}
    for label, c in (("mht", cfg), ("gnn", cfg.gnn())):
        res[label] = {str(n): round(time_steps(c, n, args.repeats), 3) for n in TARGETS}
        dense = time_dense(c, args.repeats)
        res[label].update({f"dense_{k}": round(v, 3) for k, v in dense.items()})
    if args.json:
        print(json.dumps(res))
        return
    print(f"median ms per step, 20 clutter detections per scan (motion model: {cfg.motion.model}); "
          f"x5 = cost / cost at {TARGETS[0]} targets")
    print(table(res))
    ok = res["mht"]["20"] <= TARGET_MS_AT_20
    print(f"target <= {TARGET_MS_AT_20} ms at 20 targets (MHT): {'met' if ok else 'NOT met'}")
    ok = res["mht"]["dense_p99"] < TARGET_P99_MS_DENSE
    print(f"target p99 < {TARGET_P99_MS_DENSE} ms in dense clutter (MHT): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
