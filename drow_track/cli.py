"""drow-track: detections JSON Lines in, tracks JSON Lines out.

Detections whose class is not in the configured class set are an error naming the file and
line, unless --drop-unknown-classes is given (then they are ignored).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from .config import ConfigError, TrackerConfig, default_config_path, load_config
from .io_jsonl import FormatError, read_detections, track_record, write_jsonl
from .tracker import Tracker

"""The project's shipped tracker YAML (present in a source checkout)."""


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(prog="drow-track", description=__doc__.splitlines()[0])
    p.add_argument("--detections", required=True, help="detections JSON Lines (from drow-detect)")
    p.add_argument("--out", required=True, help="tracks JSON Lines to write")
    p.add_argument("--config", help="tracker YAML (default: the project's config/tracker.yaml "
                   "when present, else the built-in defaults, which equal it)")
    p.add_argument("--plot", help="write a trajectory plot to this PNG")
    p.add_argument("--include-tentative", action="store_true", help="also output tentative tracks")
    p.add_argument("--drop-unknown-classes", action="store_true",
                   help="ignore detections of classes outside the configured set instead of failing")
    p.add_argument("--assume-fixed-frame", action="store_true",
                   help="take detections without a 'pose' as already in the fixed frame even if "
                        "their frame_id is another (only right for a sensor that never moved)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on bad input or config)."""
    args = build_parser().parse_args(argv)
    try:
        default = default_config_path()
        config_path = args.config or (default if default.is_file() else None)
        cfg = load_config(config_path) if config_path else TrackerConfig()
        scans = read_detections(args.detections, cfg.classes.names, args.drop_unknown_classes,
                                args.assume_fixed_frame)
        tracker = Tracker(cfg)
        records = []
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        with out.open("w") as f:
            for scan in tqdm(scans, desc="tracking", unit="scan", disable=len(scans) < 500):
                sensor = scan.pose[:2] if scan.pose is not None else None
                tracks = tracker.step(scan.stamp, scan.detections, args.include_tentative, sensor)
                rec = track_record(scan.seq, scan.stamp, tracks)
                write_jsonl(f, rec)
                records.append(rec)
        if tracker.out_of_order:
            print(f"drow-track: refused {tracker.out_of_order} out-of-order scans (their lines "
                  f"repeat the previous tracks)", file=sys.stderr)
        if args.plot:
            from .plot import plot_tracks

            Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
            plot_tracks(records, args.plot, scans)
    except (ConfigError, FormatError, OSError) as exc:
        print(f"drow-track: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
