"""Scans per second through the perception pipeline, and where the time goes.

python benchmarks/pipeline.py [--scans N] [--repeats R] [--log FILE.mcap]

Rows (median and 95th percentile ms per scan over R runs, and scans/s):
- `detect(scan)` alone on the same scans in float32 (the baseline, measured in the same run)
  and, where the CPU has AMX tiles, in bfloat16 (`inference.precision`, drow-run's default);
- `Pipeline.scan` (detector + frames + static-structure test + tracker) on one simulated
  450-beam laser, and the same without the static-structure test (`fusion.static_structure`);
- the same on the two MiR lasers of `../shared/realdata/mir_two_scanners.mcap` when present
  (541 beams each; identity mounts: only the time is measured here, not the frames);
- `drow-run` end to end on the simulated log (reading, copying, encoding the outputs), per
  scan of the whole command, and without its start-up (importing torch, loading the model:
  the start-up row, in ms once per run).
Target (issue 13): >= 60 scans/s end to end on the 2 cores.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from drow_detect.data.mcap_io import McapLog
from drow_detect.detector import Detector
from drow_detect.scan import Scan
from fusion.config import FusionConfig, LaserConfig, OdometryConfig, StaticStructureConfig
from fusion.pipeline import Pipeline

REPO = Path(__file__).resolve().parent.parent
MIR = REPO.parent / "shared" / "realdata" / "mir_two_scanners.mcap"
TARGET_SCANS_PER_S = 60.0


def _scans(path: Path, topics: list[str], n: int) -> list[tuple[str, Scan]]:
    out = []
    for topic, _, m in McapLog(path).messages(topics):
        out.append((topic, Scan.from_ros(m, seq=len(out))))
        if len(out) >= n:
            break
    return out


def _row(name: str, per_scan_s: list[float]) -> str:
    ms = np.array(per_scan_s) * 1e3
    return (f"{name:<34} {np.median(ms):8.2f} {np.percentile(ms, 95):8.2f} "
            f"{1e3 / np.mean(ms):9.1f}")


def time_startup(repeats: int) -> list[float]:
    """Seconds from a fresh interpreter to a loaded pipeline (what drow-run pays once)."""
    code = "from fusion.pipeline import Pipeline; Pipeline()"
    walls = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
        walls.append(time.perf_counter() - t0)
    return walls


def time_detect(det: Detector, scans: list[tuple[str, Scan]], repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        for _, s in scans:
            t0 = time.perf_counter()
            det.detect(s)
            out.append(time.perf_counter() - t0)
    return out


def time_pipeline(det: Detector, scans: list[tuple[str, Scan]], repeats: int,
                  static: bool = True) -> list[float]:
    """Per scan s of `Pipeline.scan`; `static`: with the static-structure test (the default)."""
    logging.getLogger("fusion.pipeline").setLevel(logging.ERROR)  # timing only: frames unchecked
    topics = sorted({t for t, _ in scans})
    cfg = FusionConfig(lasers=tuple(LaserConfig(topic=t, mount=(0.0, 0.0, 0.0)) for t in topics),
                       odometry=OdometryConfig(source="stationary"), reorder_window_s=0.0,
                       static_structure=StaticStructureConfig(enabled=static))
    out = []
    for _ in range(repeats):
        pipe = Pipeline(cfg, detector=det)
        for topic, s in scans:
            t0 = time.perf_counter()
            pipe.scan(topic, s)
            out.append(time.perf_counter() - t0)
    return out


def time_drow_run(log: Path, repeats: int) -> tuple[list[float], int]:
    n = McapLog(log).topics()["/scan"].count or 0
    walls = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "fusion.run_cli", str(log), "--out",
                            f"{tmp}/out{k}.mcap", "-q"], check=True, capture_output=True)
            walls.append(time.perf_counter() - t0)
    return [w / n for w in walls], n


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scans", type=int, default=300, help="scans per run (default 300)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--log", type=Path, help="a simulated log (default: drow-sim writes one)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log = args.log
        if log is None:
            subprocess.run(["drow-sim", "--out", tmp, "--split", "test", "--scans",
                            str(args.scans), "--seed", "3", "--format", "mcap"], check=True,
                           capture_output=True)
            log = next((Path(tmp) / "test").glob("*.mcap"))
        det32 = Detector.load(None)
        det = Detector.load(None, precision="auto")  # as drow-run's default config
        sim = _scans(log, ["/scan"], args.scans)
        rows = [_row("detect(scan), 450 beams, float32", time_detect(det32, sim, args.repeats))]
        if det.precision != det32.precision:
            rows.append(_row(f"detect(scan), 450 beams, {det.precision}",
                             time_detect(det, sim, args.repeats)))
        rows.append(_row(f"Pipeline.scan, 1 laser (450), {det.precision}",
                         time_pipeline(det, sim, args.repeats)))
        rows.append(_row("  the same, static structure off",
                         time_pipeline(det, sim, args.repeats, static=False)))
        if MIR.is_file():
            mir = _scans(MIR, McapLog(MIR).scan_topics(), args.scans)
            rows.append(_row("Pipeline.scan, 2 MiR lasers (541)",
                             time_pipeline(det, mir, args.repeats)))
        per_scan, n = time_drow_run(log, args.repeats)
        startup = time_startup(args.repeats)
        rows.append(_row(f"drow-run end to end ({n} scans)", per_scan))
        rows.append(_row("drow-run without start-up",
                         [w - float(np.median(startup)) / n for w in per_scan]))
        rows.append(f"{'start-up (ms once per run)':<34} {np.median(startup) * 1e3:8.0f}")
    print(f"{'':<34} {'median':>8} {'p95':>8} {'scans/s':>9}   (ms per scan; {args.repeats} runs)")
    print("\n".join(rows))
    rate = 1.0 / float(np.mean(per_scan))
    steady = 1.0 / (float(np.mean(per_scan)) - float(np.median(startup)) / n)
    print(f"target >= {TARGET_SCANS_PER_S:g} scans/s end to end: "
          f"{'met' if rate >= TARGET_SCANS_PER_S else 'not met'} ({rate:.1f} over {n} scans "
          f"with the start-up; {steady:.1f} without it, what a longer log approaches)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
