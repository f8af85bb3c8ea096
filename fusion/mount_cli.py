"""`drow-mount`: estimate a laser's mount relative to another from a log, for config/fusion.yaml.

    drow-mount LOG.mcap --reference TOPIC --laser TOPIC [--reference-mount X Y YAW]
               [--guess X Y YAW] [--pairs N] [--search-radius M] [--odom-topic TOPIC] [-q]

Matches the two lasers' scans of static structure (see `fusion.mount_estimate`) and prints a YAML
snippet to paste under `lasers:` of config/fusion.yaml: the reference laser with the mount given
(default: at the base origin, i.e. the base frame is the reference laser's), and the laser with
the estimate composed with it. The quality numbers are YAML comments above it. Bad input (a
missing topic, a truncated file, scans that do not overlap) is a one-line error and exit 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from drow_detect.data.mcap_io import McapLog
from drow_detect.outputs import report_errors
from drow_detect.cli_options import at_least_one, finite_number, positive_number
from drow_detect.poses import Pose
from fusion.mount_estimate import (MatchParams, MountEstimate, PairSelection, estimate_mount,
                                   pair_scans, read_log)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-mount", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, help="MCAP log with both lasers' LaserScan topics")
    p.add_argument("--reference", required=True, metavar="TOPIC",
                   help="LaserScan topic of the laser whose mount is known (or taken as base)")
    p.add_argument("--laser", required=True, metavar="TOPIC",
                   help="LaserScan topic of the laser whose mount is estimated")
    p.add_argument("--reference-mount", type=finite_number, nargs=3, metavar=("X", "Y", "YAW"),
                   default=None, help="the reference laser in the base frame (m, m, rad); "
                                      "default 0 0 0: the base frame is the reference laser's")
    p.add_argument("--guess", type=finite_number, nargs=3, metavar=("X", "Y", "YAW"),
                   default=(0.0, 0.0, 0.0),
                   help="rough pose of the laser in the reference laser's frame (m, m, rad); "
                        "yaw is searched over 360 deg, translation within --search-radius "
                        "of it (default 0 0 0)")
    p.add_argument("--pairs", type=at_least_one, default=60, metavar="N",
                   help="pairs of scans matched, spread over the log (default 60)")
    p.add_argument("--search-radius", type=positive_number, default=MatchParams.search_radius_m,
                   metavar="M", help="translations searched around the guess's (default "
                                     f"{MatchParams.search_radius_m:g} m)")
    p.add_argument("--odom-topic", default=None,
                   help="the Odometry topic (needed if the log has several; default: the only "
                        "one, else /tf odom -> base, else the robot is taken to stand still)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return p


def yaml_topic(name: str) -> str:
    """A topic as a YAML scalar: plain where that is safe, else double-quoted."""
    return name if re.fullmatch(r"[A-Za-z0-9_/][A-Za-z0-9_/.\-]*", name) else json.dumps(name)


def _mount(pose: Pose) -> str:
    return f"[{pose[0]:.4f}, {pose[1]:.4f}, {pose[2]:.6f}]"


def snippet(args: argparse.Namespace, argv: Sequence[str], est: MountEstimate,
            sel: PairSelection, odometry: str) -> str:
    """The YAML printed: quality as comments, then the two `lasers:` entries."""
    rel, sd = est.relative, est.spread
    lines = [
        f"# drow-mount {shlex.join(argv)}",
        f"# {args.laser} in the frame of {args.reference}: x {rel[0]:.4f} m, y {rel[1]:.4f} m, "
        f"yaw {math.degrees(rel[2]):.2f} deg ({rel[2]:.6f} rad)",
        f"# quality: RMS {est.rms_m:.4f} m over {est.n_inliers} inlier points "
        f"({100 * est.inlier_fraction:.1f} % of {est.n_points} laser points); "
        f"{100 * est.conflict_fraction:.1f} % in the reference's free space",
        f"# {est.pairs_used} pairs of {sel.candidates} usable (odometry: {odometry}); spread "
        f"(std over pairs): x {sd[0]:.4f} m, y {sd[1]:.4f} m, yaw {math.degrees(sd[2]):.3f} deg",
        f"# the next best yaw basin scores {est.runner_up:.2f} of this one (near 1: ambiguous)",
    ]
    if sel.dropped:
        lines.append("# left out: " + "; ".join(f"{n} scans: {why}"
                                                for why, n in sorted(sel.dropped.items())))
    if args.reference_mount is None:
        lines.append("# no --reference-mount: the base frame below is the reference laser's own")
    lines += [
        "# paste under `lasers:` (mount: x, y m; yaw rad, in the base frame)",
        f"  - {{topic: {yaml_topic(args.reference)}, mount: {_mount(est.reference_mount)}}}"
        f"  # reference, as given",
        f"  - {{topic: {yaml_topic(args.laser)}, mount: {_mount(est.mount)}}}"
        f"  # estimated by drow-mount",
    ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    return report_errors("drow-mount", lambda: _run(args, argv), args.log)


def _run(args: argparse.Namespace, argv: Sequence[str]) -> int:
    t0 = time.perf_counter()
    reference_mount: Pose = tuple(args.reference_mount or (0.0, 0.0, 0.0))  # type: ignore
    params = MatchParams(search_radius_m=args.search_radius)
    mcap = McapLog(args.log)
    topics = mcap.topics()
    total = sum((topics[t].count or 0) for t in (args.reference, args.laser) if t in topics)
    with tqdm(total=total or None, unit="scan", desc="drow-mount: reading",
              disable=args.quiet or None) as bar:
        scans = read_log(mcap, args.reference, args.laser, args.odom_topic, bar)
    sel = pair_scans(scans.reference, scans.laser, scans.odometry, reference_mount,
                     args.pairs, params)
    with tqdm(total=params.candidates + len(sel.pairs), unit="step",
              desc="drow-mount: matching", disable=args.quiet or None) as bar:
        est = estimate_mount(sel.pairs, tuple(args.guess), reference_mount, params, bar)
    sys.stdout.write(snippet(args, argv, est, sel, scans.odometry_source))
    print(f"drow-mount: {est.pairs_used} pairs matched in {time.perf_counter() - t0:.1f} s",
          file=sys.stderr)
    return 0

if __name__ == "__main__":
    sys.exit(main())
