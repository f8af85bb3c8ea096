"""`drow-self-mask`: find the beams that see the robot itself in a log, for `mask_deg`.

    drow-self-mask LOG.mcap [--topics T ...] [--max-range M] [--min-share S] [--max-spread M] [-q]

For each LaserScan topic (default: all of the log's), the beams whose return lies within
`--max-range` and barely moves in nearly every scan (`fusion.self_mask.find_self_mask`) are
printed as a YAML `lasers:` snippet with `mask_deg` intervals, the evidence as comments. Use a
log in which the robot moves: on a standing robot a wall closer than `--max-range` for the whole
log looks like its body. Bad input is a one-line error and exit 2.
"""

from __future__ import annotations

import argparse
import itertools
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from drow_detect.cli_options import at_least_one, positive_number
from drow_detect.data.mcap_io import McapLog
from drow_detect.outputs import report_errors
from fusion.mount_cli import yaml_topic
from fusion.self_mask import find_self_mask


def _share(text: str) -> float:
    value = positive_number(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-self-mask", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, help="MCAP log with LaserScan topics (a moving robot)")
    p.add_argument("--topics", nargs="+", default=None, help="LaserScan topics (default: all)")
    p.add_argument("--max-range", type=positive_number, default=0.6, metavar="M",
                   help="a body return is at most this far from the laser (default 0.6 m)")
    p.add_argument("--min-share", type=_share, default=0.95, metavar="S",
                   help="... in at least this share of the scans (default 0.95)")
    p.add_argument("--max-spread", type=positive_number, default=0.03, metavar="M",
                   help="... with an inter-quartile range of at most this (default 0.03 m)")
    p.add_argument("--margin", type=int, default=1, metavar="BEAMS",
                   help="widen each interval by this many beams on both sides (default 1)")
    p.add_argument("--max-scans", type=at_least_one, default=None, metavar="N",
                   help="read at most N scans per topic (default: all)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    if args.margin < 0:
        print("drow-self-mask: error: --margin must be >= 0", file=sys.stderr)
        return 2
    return report_errors("drow-self-mask", lambda: _run(args, argv), args.log)


def _run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    lines = [f"# drow-self-mask {shlex.join(argv)}", "lasers:"]
    mcap = McapLog(args.log)
    topics = args.topics or mcap.scan_topics()
    known = mcap.topics()
    for topic in topics:
        if topic not in known:
            raise ValueError(f"{args.log}: no topic {topic} (has {sorted(known)})")
        scans = tqdm(mcap.scans(topic), total=known[topic].count, unit="scan", desc=topic,
                     disable=args.quiet or None, leave=False)
        if args.max_scans:
            scans = itertools.islice(scans, args.max_scans)
        intervals, ev = find_self_mask(scans, args.max_range, args.min_share,
                                       args.max_spread, args.margin,
                                       where=f"{args.log}: topic {topic}")
        lines.append(f"  # {topic}: {int(ev['beams'])} beams near and steady in "
                     f"{int(ev['scans'])} scans ({100 * ev['share_of_returns']:.1f} % of "
                     f"its returns)")
        mask = ", ".join(f"[{lo:g}, {hi:g}]" for lo, hi in intervals)
        lines.append(f"  - {{topic: {yaml_topic(topic)}, mask_deg: [{mask}]}}")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
