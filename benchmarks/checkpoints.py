"""Median `detect(scan)` time of several checkpoints on the same scan, in alternating rounds.

`benchmarks/detector.py` times the stages of one random network; this compares real checkpoints
(the shipped default against a previous one, say) where their weights, voting and votes differ.
Each round times every checkpoint back to back, so a noisy machine slows them alike.

    python benchmarks/checkpoints.py --model drow_detect/weights/default.pt OLD.pt [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from detector import median_ms, synthetic_scan  # noqa: E402

from drow_detect.detector import Detector  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", type=Path, nargs="+", required=True, help="checkpoints to time")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=200, help="calls per checkpoint and round")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--beams", type=int, default=450)
    ap.add_argument("--precision", choices=("float32", "bfloat16", "auto"), default="float32")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args(argv)
    if args.rounds < 1 or args.repeats < 1:
        ap.error("--rounds and --repeats must be >= 1")
    torch.set_num_threads(args.threads)
    load_before = os.getloadavg()[0]
    scan = synthetic_scan(beams=args.beams)
    dets = {str(p): Detector.load(p, precision=args.precision) for p in args.model}
    if any(d.temporal for d in dets.values()):
        ap.error("temporal checkpoints need a history: time them with benchmarks/detector.py")
    rounds: dict[str, list[float]] = {k: [] for k in dets}
    found = {k: len(d.detect(scan)) for k, d in dets.items()}
    for _ in range(args.rounds):
        for name, det in dets.items():
            for _ in range(10):  # warm caches
                det.detect(scan)
            ts = []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                det.detect(scan)
                ts.append(time.perf_counter() - t0)
            rounds[name].append(median_ms(ts))
    res = {"beams": scan.n_beams, "threads": torch.get_num_threads(), "repeats": args.repeats,
           "load_average": load_before,
           "models": {k: {"round_medians_ms": v, "median_ms": float(np.median(v)),
                          "detections": found[k], "offsets": dets[k].config.network.offsets,
                          "precision": dets[k].precision} for k, v in rounds.items()}}
    if args.json:
        print(json.dumps(res))
        return 0
    print(f"detect(scan), {scan.n_beams} beams, {res['threads']} threads, median of "
          f"{args.repeats} calls per round, 1-min load {load_before:.2f}")
    print(f"{'checkpoint':<44}{'offsets':>10}{'rounds (ms)':>26}{'median':>9}")
    for k, m in res["models"].items():
        per = " ".join(f"{v:.2f}" for v in m["round_medians_ms"])
        print(f"{k:<44}{m['offsets']:>10}{per:>26}{m['median_ms']:>9.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
