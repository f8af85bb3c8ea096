"""drow-track: detections JSON Lines in, tracks JSON Lines out.

Detections whose class is not in the configured class set are an error naming the file and
line, unless --drop-unknown-classes is given (then they are ignored).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from tqdm import tqdm

from .config import ConfigError, TrackerConfig, load_config
from .io_jsonl import FormatError, read_detections, track_record, write_jsonl
from .tracker import Tracker


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(prog="drow-track", description=__doc__.splitlines()[0])
    p.add_argument("--detections", required=True, help="detections JSON Lines (from drow-detect)")
    p.add_argument("--out", required=True, help="tracks JSON Lines to write")
    p.add_argument("--config", help="tracker YAML (default: built-in defaults = config/tracker.yaml)")
    p.add_argument("--plot", help="write a trajectory plot to this PNG")
    p.add_argument("--include-tentative", action="store_true", help="also output tentative tracks")
    p.add_argument("--drop-unknown-classes", action="store_true",
                   help="ignore detections of classes outside the configured set instead of failing")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on bad input or config)."""
    args = build_parser().parse_args(argv)
    try:
        cfg = load_config(args.config) if args.config else TrackerConfig()
        scans = read_detections(args.detections, cfg.classes.names, args.drop_unknown_classes)
    except (ConfigError, FormatError, OSError) as exc:
        print(f"drow-track: error: {exc}", file=sys.stderr)
        return 2
    tracker = Tracker(cfg)
    records = []
    with open(args.out, "w") as f:
        for scan in tqdm(scans, desc="tracking", unit="scan", disable=len(scans) < 500):
            sensor = scan.pose[:2] if scan.pose is not None else None
            tracks = tracker.step(scan.stamp, scan.detections, args.include_tentative, sensor)
            rec = track_record(scan.seq, scan.stamp, tracks)
            write_jsonl(f, rec)
            records.append(rec)
    if tracker.out_of_order:
        print(f"drow-track: refused {tracker.out_of_order} out-of-order scans", file=sys.stderr)
    if args.plot:
        from .plot import plot_tracks

        plot_tracks(records, args.plot, scans)
    return 0


if __name__ == "__main__":
    sys.exit(main())
