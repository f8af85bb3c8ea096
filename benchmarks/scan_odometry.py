"""Laser odometry (`odometry.source: scan_match`) against each log's own odometry, and its speed.

Each case is a log and the pipeline config that gives its lasers' mounts and self-masks
(`LOG.mcap[:CONFIG.yaml]`). The matched laser is the config's `odometry.scan_match.topic` (or its
first laser); its scans, self-masked as `drow-run` does, go through `fusion.ScanOdometry`. Where
the log also has odometry (an Odometry topic or /tf odom -> base), the relative pose error over
`--window` seconds compares the two: for every matched scan, the base's motion to the matched
scan `--window` s later by laser odometry and by the log's (translation in cm, rotation in
degrees; median and 95th percentile), and the distance the log's odometry travelled. Wheel
odometry is no ground truth (it slips and drifts); `--sim N` adds a simulated log of N scans
whose odometry is the true pose (odometry noise off), where it is.

    python benchmarks/scan_odometry.py [LOG.mcap[:CONFIG.yaml] ...] [--sim 1000] [--window 1.0]
                                       [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from drow_detect.data.mcap_io import McapLog  # noqa: E402
from drow_detect.data.odometry import OdometryError  # noqa: E402
from drow_detect.poses import relative  # noqa: E402
from fusion.config import load_fusion_config  # noqa: E402
from fusion.mount_estimate import log_odometry  # noqa: E402
from fusion.replay import plan_log  # noqa: E402
from fusion.scan_odometry import ScanOdometry  # noqa: E402
from fusion.self_mask import SelfMask  # noqa: E402

REAL = Path(__file__).resolve().parent.parent.parent / "shared" / "realdata"
CONFIGS = Path(__file__).resolve().parent.parent / "config"
DEFAULT_CASES = [f"{REAL / 'leigh_empty_room.mcap'}:{CONFIGS / 'fusion_empty_room.yaml'}",
                 f"{REAL / 'mir_two_scanners.mcap'}:{CONFIGS / 'fusion_mir.yaml'}",
                 f"{REAL / 'carmen_corridor_2008.mcap'}:{CONFIGS / 'fusion_carmen.yaml'}"]
SIM_CONFIG = """robot:
  odometry: {scale_sigma_v: 0.0, scale_sigma_w: 0.0, curvature_bias_sigma: 0.0,
             noise_ds_per_sqrt_m: 0.0, noise_dth_per_sqrt_rad: 0.0, noise_dth_per_sqrt_m: 0.0}
"""


def run_case(log_path: Path, config: Path | None, window_s: float) -> dict:
    """One log's laser odometry: counts, time per scan, and the error against its odometry."""
    cfg = load_fusion_config(config)
    cfg = cfg.model_copy(update={"odometry": cfg.odometry.model_copy(
        update={"source": "scan_match"})})
    mcap = McapLog(log_path)
    plan = plan_log(mcap, cfg)
    topic = plan.odometry_topic
    mount = plan.mounts[topic]
    mask = SelfMask.from_config(cfg)
    odo = ScanOdometry(mount, cfg.odometry.scan_match)
    stamps, poses, times, n = [], [], [], 0
    for scan in mcap.scans(topic):
        n += 1
        scan, _ = mask.apply(topic, scan, mount)
        t0 = time.perf_counter()
        step = odo.update(scan)
        times.append(time.perf_counter() - t0)
        if step.restarted:
            stamps, poses = [], []  # the odometry starts over: compare within a run only
        if step.pose is not None:
            stamps.append(scan.stamp)
            poses.append(step.pose)
    row = {"log": log_path.name, "laser": topic, "scans": n,
           "matched": odo.counters["scan_match_matched"],
           "refused": n - 1 - odo.counters["scan_match_matched"]
           - odo.counters["scan_match_restarts"],
           "restarts": odo.counters["scan_match_restarts"],
           "keyframes": odo.counters["scan_match_keyframes"],
           "ms_per_scan": 1e3 * float(np.median(times))}
    wheel, source = log_odometry(mcap)
    row["reference"] = source
    if wheel is None or len(stamps) < 2:
        return row
    t = np.array(stamps)
    err_t, err_r, travelled = [], [], 0.0
    prev = None
    for i, ti in enumerate(t):
        try:
            wi = wheel.at(ti)
        except OdometryError:
            continue
        if prev is not None:
            travelled += math.hypot(wi[0] - prev[0], wi[1] - prev[1])
        prev = wi
        j = int(np.searchsorted(t, ti + window_s))
        if j >= len(t) or abs(t[j] - ti - window_s) > 0.2 * window_s:
            continue
        try:
            ref = relative(wi, wheel.at(t[j]))
        except OdometryError:
            continue
        d = relative(ref, relative(poses[i], poses[j]))
        err_t.append(100 * math.hypot(d[0], d[1]))
        err_r.append(abs(math.degrees(math.remainder(d[2], 2 * math.pi))))
    if err_t:
        row.update({"travelled_m": travelled,
                    "rpe_cm_median": float(np.median(err_t)),
                    "rpe_cm_p95": float(np.percentile(err_t, 95)),
                    "rpe_deg_median": float(np.median(err_r)),
                    "rpe_deg_p95": float(np.percentile(err_r, 95))})
    return row


def simulated_log(n_scans: int, folder: Path) -> Path:
    """A simulated test log (seed 7) whose odometry is the true base pose."""
    from evaluation.sim.cli import main as sim_main

    cfg = folder / "sim_true_odometry.yaml"
    cfg.write_text(SIM_CONFIG)
    if sim_main(["--config", str(cfg), "--out", str(folder), "--split", "test", "--scans",
                 str(n_scans), "--seed", "7", "--format", "mcap", "-q"]) != 0:
        raise RuntimeError("drow-sim failed")
    return sorted((folder / "test").glob("*.mcap"))[0]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("cases", nargs="*", help="LOG.mcap[:CONFIG.yaml] (default: the real logs)")
    p.add_argument("--sim", type=int, default=0, metavar="N",
                   help="also a simulated log of N scans with true odometry")
    p.add_argument("--window", type=float, default=1.0, help="RPE window (s)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    args = p.parse_args(argv)
    cases = [(Path(c.split(":")[0]), Path(c.split(":")[1]) if ":" in c else None)
             for c in (args.cases or DEFAULT_CASES)]
    cases = [(log, cfg) for log, cfg in cases if log.is_file() or print(
        f"skipped: {log} is missing", file=sys.stderr)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        if args.sim:
            cases.append((simulated_log(args.sim, Path(tmp)), None))
        for log, cfg in cases:
            rows.append(run_case(log, cfg, args.window))
            print(f"done: {log.name}", file=sys.stderr)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    cols = ["log", "laser", "scans", "matched", "refused", "restarts", "keyframes",
            "ms_per_scan", "reference", "travelled_m", "rpe_cm_median", "rpe_cm_p95",
            "rpe_deg_median", "rpe_deg_p95"]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(f"{r[c]:.2f}" if isinstance(r.get(c), float) else str(r.get(c, "-"))
                                for c in cols) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
