"""Median milliseconds per tracker step at 5, 10, 20, 40 well-separated targets, 20 clutter per scan.

python benchmarks/tracker.py [--json] [--repeats R]. Target: <= 3 ms per step at 20 targets on
2 cores, cost growing about linearly with the number of targets.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from drow_track.config import TrackerConfig
from drow_track.scenarios import many_targets
from drow_track.tracker import Tracker

TARGETS = (5, 10, 20, 40)
TARGET_MS_AT_20 = 3.0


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


def table(res: dict[str, dict[str, float]]) -> str:
    """Targets x {MHT, GNN}: median ms per step and its ratio to the smallest case's cost."""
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
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true",
                    help='print only {"mht": {"5": ms, ...}, "gnn": {...}}')
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    cfg = TrackerConfig()
    res = {
        label: {str(n): round(time_steps(c, n, args.repeats), 3) for n in TARGETS}
        for label, c in (("mht", cfg), ("gnn", cfg.gnn()))
    }
    if args.json:
        print(json.dumps(res))
        return
    print(f"median ms per step, 20 clutter detections per scan (motion model: {cfg.motion.model}); "
          f"x5 = cost / cost at {TARGETS[0]} targets")
    print(table(res))
    ok = res["mht"]["20"] <= TARGET_MS_AT_20
    print(f"target <= {TARGET_MS_AT_20} ms at 20 targets (MHT): {'met' if ok else 'NOT met'}")


if __name__ == "__main__":
    main()
