"""`drow-sim`: simulate laser recordings of care-facility areas into DROW files or MCAP logs.

    drow-sim --out DIR --split {train,val,test} --scans N --seed S [--format drow|mcap] [--plot]
             [--annotate-all | --batch-every K] [--config YAML]

Writes DIR/<split>/sim-<split>-<S>-<k>.bag.{csv,wc,wa,wp,odom2,gt.jsonl} (or .mcap), one
recording (one area) per `recording.scans_per_recording` scans (N counts the main laser's scans;
the extra lasers of `lasers:` in the config, MCAP only, scan in between). `--plot` also draws one
main-laser scan per recording with its ground truth to DIR/<split>/<stem>.png.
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
from evaluation.sim.config import (MAIN_LASER_FRAME, MAIN_LASER_TOPIC, SensorConfig,
                                   load_sim_config, with_protocol)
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
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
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
    """One MCAP log: per scan of any laser the odometry (/odom, /tf) and the scan, per main
    scan its ground truth; every laser's mount once on /tf_static (main laser first)."""
    from drow_detect.data.mcap_io import McapLogWriter

    mounts: list[tuple[str, SensorConfig]] = [(MAIN_LASER_FRAME, rec.sensor)]
    mounts += [(las.cfg.frame_id, las.sensor) for las in rec.lasers]
    kept = []
    with McapLogWriter(split_dir / f"{rec.stem}.mcap") as w:
        first = True
        last_odom = -math.inf

        def odometry(t: float, pose: tuple[float, float, float], twist: tuple[float, float]) -> None:
            nonlocal last_odom
            if t <= last_odom:  # two lasers within the stamp jitter: one odometry per stamp
                return
            last_odom = t
            w.write_odometry("/odom", t, *pose, twist[0], 0.0, twist[1])
            w.write_tf(t, "odom", "base_link", *pose)

        for f in frames:
            t = f.scan.stamp
            if first:
                for frame_id, s in mounts:
                    w.write_tf(t, "base_link", frame_id, s.mount_x, s.mount_y,
                               math.radians(s.mount_yaw_deg), static=True)
                first = False
            for e in f.extra_scans:
                odometry(e.scan.stamp, e.odom, e.odom_twist)
                w.write_scan(e.topic, e.scan)
            odometry(t, f.odom, f.odom_twist)
            w.write_scan(MAIN_LASER_TOPIC, f.scan)
            w.write_ground_truth(t, MAIN_LASER_FRAME, f.gt)
            if f.annotations is not None:
                w.write_annotations(t, MAIN_LASER_FRAME, f.annotations)
            kept.append(_keep(f))
            bar.update(1)
    return kept


DROW_GEOMETRY = {"n_beams": 450, "angle_min_deg": -112.25, "angle_increment_deg": 0.5}


def drow_format_problem(cfg) -> str | None:
    """Why `cfg` cannot be written as DROW csv (one laser: 450 beams, -112.25 deg, 0.5 deg
    fixed), naming the key; None if it can."""
    if cfg.lasers:
        return (f"--format drow holds one laser but the config's `lasers` adds "
                f"{len(cfg.lasers)} ({', '.join(las.topic for las in cfg.lasers)}); use --format mcap")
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
        problem = drow_format_problem(cfg)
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
    n_extra = 0
    with tqdm(total=args.scans, unit="scan", disable=args.quiet, desc=f"drow-sim {args.split}") as bar:
        for rec, n in recordings(cfg, args.split, args.seed, args.scans):
            if args.format == "drow" and rec.sensor.n_beams != 450:  # drow_format_problem rules it out
                raise ValueError(f"{rec.stem}: sensor.n_beams {rec.sensor.n_beams} is not DROW's 450")
            bar.set_postfix_str(f"{rec.stem} ({rec.world.kind})")
            if args.plot:
                kept = _write_with_plot(rec, n, split_dir, bar, write)
            else:
                kept = write(rec, rec.frames(n), split_dir, bar)
            n_extra += sum(las.next for las in rec.lasers)
            for c in kept:
                if c is not None:
                    totals.update(c)
                    n_annotated += 1
    counts = ", ".join(f"{c} {totals.get(c, 0)}" for c in ("wheelchair", "walker", "person"))
    extra = (f" (and {n_extra} of the {len(cfg.lasers)} extra laser{'s' * (len(cfg.lasers) > 1)})"
             if cfg.lasers else "")
    print(f"drow-sim: {args.scans} scans{extra}, {n_annotated} annotated ({counts}) in {split_dir}")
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
