"""Simulator speed: scans per second on one core at 450 beams in a cluttered hall.

    OMP_NUM_THREADS=1 taskset -c 0 python benchmarks/simulator.py [--scans N] [--json]

Times the steady-state frame generator (motion, ray casting, sensor model, ground truth) of one
recording in a hall area; area generation and file writing are reported apart.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from evaluation.sim.config import load_sim_config  # noqa: E402
from evaluation.sim.simulator import Recording  # noqa: E402


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scans", type=int, default=3000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true", help='print {"scans_per_s": ...} only')
    args = p.parse_args()
    cfg = load_sim_config()
    cfg = cfg.model_copy(update={"world": cfg.world.model_copy(update={"clutter": 1.5})})
    t0 = time.perf_counter()
    rec = Recording(cfg, "test", args.seed, 0, kind="hall")
    t1 = time.perf_counter()
    n_obj = 0
    for f in rec.frames(args.scans):
        n_obj += len(f.gt.objects)
    t2 = time.perf_counter()
    rate = args.scans / (t2 - t1)
    if args.json:
        print(json.dumps({"scans_per_s": round(rate, 1)}))
        return
    w = rec.world
    print(f"area: hall {w.layout.bounds}, {len(w.circles)} circles + {len(w.segments)} segments, "
          f"{rec.agents.n} agents; generated in {1e3 * (t1 - t0):.1f} ms")
    print(f"{args.scans} scans at {cfg.sensor.n_beams} beams: {rate:.0f} scans/s "
          f"({1e3 / rate:.2f} ms/scan), {n_obj / args.scans:.1f} ground-truth objects per scan")


if __name__ == "__main__":
    main()
