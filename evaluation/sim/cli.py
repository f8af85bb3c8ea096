"""`drow-sim`: simulate laser recordings of care-facility areas into DROW files or MCAP logs.

    drow-sim --out DIR --split {train,val,test} --scans N --seed S [--format drow|mcap] [--plot]
             [--annotate-all | --batch-every K] [--config YAML]

Writes DIR/<split>/sim-<split>-<S>-<k>.bag.{csv,wc,wa,wp,odom2,gt.jsonl} (or .mcap), one
recording (one area) per `recording.scans_per_recording` scans. `--plot` also draws one scan
per recording with its ground truth to DIR/<split>/<stem>.png.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import Counter
from collections.abc import Iterable, Iterator
from pathlib import Path

from tqdm import tqdm

from drow_detect.outputs import OutputError, prepare_output_folder
from drow_detect.yaml_config import ConfigError
from evaluation.sim.config import load_sim_config, with_protocol
from evaluation.sim.simulator import Recording, SimFrame, recordings
from evaluation.sim.world import SPLITS


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-sim", description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True, type=Path, help="dataset root; the split goes in DIR/<split>/")
    p.add_argument("--split", required=True, choices=sorted(SPLITS))
    p.add_argument("--scans", required=True, type=int, help="number of scans to simulate")
    p.add_argument("--seed", required=True, type=int, help="seed (>= 0); with the split it fixes the areas")
    p.add_argument("--format", choices=("drow", "mcap"), default="drow")
    p.add_argument("--plot", action="store_true", help="also draw a scan per recording to a PNG")
    p.add_argument("--config", type=Path, default=None, help="simulator YAML (default: config/sim.yaml)")
    p.add_argument("--annotate-all", action="store_true", help="annotate every scan (for training)")
    p.add_argument("--batch-every", type=int, default=None, metavar="N",
                   help="annotate every Nth batch of scans (default: protocol.batch_every of the config, "
                        "4 as in DROW; 1 annotates every 5th scan of every batch, for training data)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _write_drow(rec: Recording, frames: Iterable[SimFrame], split_dir: Path, bar) -> list:
    from drow_detect.data.drow_dataset import DrowRecordingWriter

    kept = []
    with DrowRecordingWriter(split_dir, rec.stem) as w:
        for f in frames:
            w.add(f.scan, f.odom, f.annotations, f.gt)
            kept.append(_keep(f))
            bar.update(1)
    return kept


def _write_mcap(rec: Recording, frames: Iterable[SimFrame], split_dir: Path, bar) -> list:
    from drow_detect.data.mcap_io import McapLogWriter

    s = rec.sensor
    kept = []
    with McapLogWriter(split_dir / f"{rec.stem}.mcap") as w:
        first = True
        for f in frames:
            t = f.scan.stamp
            if first:
                w.write_tf(t, "base_link", "laser", s.mount_x, s.mount_y,
                           math.radians(s.mount_yaw_deg), static=True)
                first = False
            x, y, phi = f.odom
            w.write_odometry("/odom", t, x, y, phi, f.odom_twist[0], 0.0, f.odom_twist[1])
            w.write_tf(t, "odom", "base_link", x, y, phi)
            w.write_scan("/scan", f.scan)
            w.write_ground_truth(t, "laser", f.gt)
            if f.annotations is not None:
                w.write_annotations(t, "laser", f.annotations)
            kept.append(_keep(f))
            bar.update(1)
    return kept


DROW_GEOMETRY = {"n_beams": 450, "angle_min_deg": -112.25, "angle_increment_deg": 0.5}


def drow_geometry_problem(cfg) -> str | None:
    """Why `cfg` cannot be written as DROW csv (450 beams, -112.25 deg, 0.5 deg fixed), naming
    the key; None if it can."""
    s = cfg.sensor
    for key, want in DROW_GEOMETRY.items():
        if getattr(s, key) != want:
            return (f"--format drow needs the DROW geometry (450 beams, -112.25 deg, 0.5 deg) but "
                    f"sensor.{key} is {getattr(s, key)} (want {want}); use --format mcap for other sensors")
    key = cfg.variety.sensor.changes_geometry
    if key is not None:
        return (f"--format drow needs the DROW geometry (450 beams, -112.25 deg, 0.5 deg) but "
                f"variety.sensor.{key} draws other beam layouts per recording; use --format mcap")
    return None


def _keep(f: SimFrame) -> Counter | None:
    """Per-frame summary for the report (class counts on annotated scans)."""
    return Counter(o.cls for o in f.gt.objects) if f.annotated else None


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.scans < 1:
        print("drow-sim: --scans must be >= 1", file=sys.stderr)
        return 2
    if args.seed < 0:
        print("drow-sim: --seed must be >= 0", file=sys.stderr)
        return 2
    try:
        cfg = load_sim_config(args.config)
    except ConfigError as exc:
        print(f"drow-sim: {exc}", file=sys.stderr)
        return 2
    try:
        cfg = with_protocol(cfg, args.annotate_all, args.batch_every)
    except ValueError as exc:
        print(f"drow-sim: --batch-every: {exc}", file=sys.stderr)
        return 2
    if args.format == "drow":
        problem = drow_geometry_problem(cfg)
        if problem is not None:
            print(f"drow-sim: {problem}", file=sys.stderr)
            return 2
    split_dir = args.out / args.split
    try:
        prepare_output_folder(split_dir, [args.config])
    except OutputError as exc:
        print(f"drow-sim: error: {exc}", file=sys.stderr)
        return 2
    write = _write_drow if args.format == "drow" else _write_mcap
    totals: Counter[str] = Counter()
    n_annotated = 0
    with tqdm(total=args.scans, unit="scan", disable=args.quiet, desc=f"drow-sim {args.split}") as bar:
        for rec, n in recordings(cfg, args.split, args.seed, args.scans):
            if args.format == "drow" and rec.sensor.n_beams != 450:  # drow_geometry_problem rules it out
                raise ValueError(f"{rec.stem}: sensor.n_beams {rec.sensor.n_beams} is not DROW's 450")
            bar.set_postfix_str(f"{rec.stem} ({rec.world.kind})")
            if args.plot:
                kept = _write_with_plot(rec, n, split_dir, bar, write)
            else:
                kept = write(rec, rec.frames(n), split_dir, bar)
            for c in kept:
                if c is not None:
                    totals.update(c)
                    n_annotated += 1
    counts = ", ".join(f"{c} {totals.get(c, 0)}" for c in ("wheelchair", "walker", "person"))
    print(f"drow-sim: {args.scans} scans, {n_annotated} annotated ({counts}) in {split_dir}")
    return 0


def _write_with_plot(rec: Recording, n: int, split_dir: Path, bar, write) -> list:
    """Write the recording, remembering the annotated scan with the most objects; plot that one."""
    from evaluation.sim.plot import plot_frame

    best: list = []

    def watched() -> Iterator[SimFrame]:
        for f in rec.frames(n):
            if not best or (f.annotated and len(f.gt.objects) > len(best[0].gt.objects)):
                best[:] = [f, rec.agents.primitives()]
            yield f

    kept = write(rec, watched(), split_dir, bar)
    plot_frame(best[0], split_dir / f"{rec.stem}.png", rec, best[1])
    return kept


if __name__ == "__main__":
    sys.exit(main())
