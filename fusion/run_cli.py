"""`drow-run`: replay a log through the perception pipeline, write the tracks beside its topics.

    drow-run LOG.mcap --out OUT.mcap [--config config/fusion.yaml] [--jsonl TRACKS.jsonl]
                      [--plot TRACKS.png] [--model CKPT] [--stationary | --scan-match] [-q]

OUT.mcap holds every input message (unchanged, with its log time) plus, per processed scan,
its detections (`/drow/detections/<laser topic>`, PointCloud2 in the laser frame) and the tracks
after it (`/drow/tracks` PointCloud2, `/drow/tracks/poses` PoseArray, `/drow/tracks/markers`
MarkerArray, all in odom), and `/diagnostics` once per second of log time (counters of dropped
scans and resets). Deterministic: the output holds no wall-clock value. A truncated input gives
the output of everything readable (exit 2, the message says it is partial).
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path

from tqdm import tqdm

from drow_detect.data.mcap_io import McapLog, McapLogWriter
from drow_detect.outputs import (OutputError, atomic_output, check_distinct, check_output_file,
                                 one_line, os_error, refuse_appending, summary_stream)
from drow_track.config import default_config_path as default_tracker_config
from fusion.config import FusionConfig, default_fusion_config_path, load_fusion_config


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-run", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", type=Path, help="input MCAP log (LaserScan topics, odometry, /tf)")
    p.add_argument("--out", type=Path, required=True, help="output MCAP log")
    p.add_argument("--config", type=Path, help="pipeline YAML (default: config/fusion.yaml)")
    p.add_argument("--jsonl", type=Path, help="also write the tracks as JSON Lines (drow-track's)")
    p.add_argument("--model", type=Path, help="detector checkpoint (overrides the config's)")
    p.add_argument("--plot", type=Path, metavar="PNG",
                   help="draw the tracks over the map of laser returns, with velocity arrows")
    motion = p.add_mutually_exclusive_group()
    motion.add_argument("--stationary", action="store_true",
                        help="the robot stands still (odom = base): logs without odometry")
    motion.add_argument("--scan-match", action="store_true",
                        help="the robot's motion from its first laser's scans (odometry.source "
                             "scan_match: logs of a moving robot without odometry)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return p


def _config(args: argparse.Namespace) -> FusionConfig:
    cfg = load_fusion_config(args.config)
    update = {}
    if args.model is not None:
        update["model"] = str(args.model)
    if args.stationary or args.scan_match:
        source = "stationary" if args.stationary else "scan_match"
        update["odometry"] = cfg.odometry.model_copy(update={"source": source})
    return cfg.model_copy(update=update) if update else cfg


def odometry_source(plan) -> str:
    """Where the base poses came from, for the summary line: the Odometry topic, /tf, or none."""
    if plan.odometry == "odometry":
        return f"Odometry topic {plan.odometry_topic}"
    if plan.odometry == "tf":
        return "/tf"
    if plan.odometry == "scan_match":
        return f"scan matching of {plan.odometry_topic}"
    return "none (stationary: odom = base)"


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    replay = None
    t0 = time.perf_counter()
    try:
        cfg = _config(args)
        # every file the run reads, also those the config names
        inputs = [args.log, args.config or default_fusion_config_path(), args.model, cfg.model,
                  cfg.tracker_config or default_tracker_config()]
        check_distinct([args.out, args.jsonl, args.plot])
        check_output_file(args.out, inputs)
        for extra in (args.jsonl, args.plot):
            if extra is not None:
                check_output_file(extra, inputs)
        if args.plot is not None and args.plot.suffix.lower() not in (".png", ".pdf", ".svg"):
            raise ValueError(f"{args.plot}: --plot writes an image (.png, .pdf or .svg)")
        from fusion.pipeline import NOTED_COUNTERS, Pipeline  # lazily: loads torch
        from fusion.replay import Replay, plan_log

        mcap = McapLog(args.log)
        plan = plan_log(mcap, cfg)
        for note in plan.notes:
            print(f"drow-run: {note}", file=sys.stderr)
        pipe = Pipeline(cfg, mounts=plan.mounts, stationary=plan.odometry == "stationary")
        replay = Replay(mcap, cfg, pipe, plan)
        if args.plot is not None:
            from fusion.plot import RunPicture

            replay.picture = RunPicture()
        total = sum(mcap.topics()[t].count or 0 for t in plan.lasers)
        with ExitStack() as stack:
            fp = stack.enter_context(atomic_output(args.out, inputs, mode="wb"))
            if not fp.seekable():  # the MCAP writer asks for positions (its index, summary)
                raise OutputError(f"{args.out}: a pipe or terminal; an MCAP log must be "
                                  f"written to a file (--jsonl /dev/stdout streams the tracks)")
            refuse_appending(fp, args.out, "an MCAP log (its index holds byte offsets)")
            jfp = (stack.enter_context(atomic_output(args.jsonl, [*inputs, args.out]))
                   if args.jsonl is not None else None)
            bar = stack.enter_context(tqdm(total=total or None, unit="scan", desc="drow-run",
                                           disable=args.quiet or None))
            writer = McapLogWriter(fp)
            try:
                replay.run(writer, jfp, bar)
            except (ValueError, RuntimeError):
                replay.finish(writer, jfp)  # what was read before the bad part
                raise
            finally:
                writer.close()
    except (ValueError, RuntimeError) as exc:
        done = (f"; the output is partial: {replay.stats.results} scans processed, written to "
                f"{args.out}" if replay is not None and replay.stats.messages else "")
        print(f"drow-run: error: {one_line(exc)}{done}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"drow-run: error: {os_error(exc, args.out)}", file=sys.stderr)
        return 2
    if replay.picture is not None:
        try:
            replay.picture.draw(args.plot, f"{args.log.name}: {len(replay.picture.paths)} "
                                           f"tracks; arrows: 1 s of motion")
        except (OSError, ValueError) as exc:
            print(f"drow-run: error: {args.plot}: the plot could not be written: "
                  f"{one_line(exc)} (the log was written: {args.out})", file=sys.stderr)
            return 2
    wall = time.perf_counter() - t0
    c = pipe.counters
    if c["scans"] and not c["tracked"]:
        print(f"drow-run: error: none of the {c['scans']} scans could be tracked (dropped: "
              f"{dict(sorted((k, v) for k, v in c.items() if k != 'scans'))}); the output "
              f"holds the input only: {args.out}", file=sys.stderr)
        return 2
    dropped = {k: v for k, v in sorted(c.items()) if k not in ("scans", "tracked", *NOTED_COUNTERS)}
    noted = {k: c[k] for k in NOTED_COUNTERS if c[k]}
    print(f"drow-run: {c['scans']} scans, {c['tracked']} tracked in {wall:.1f} s "
          f"({c['tracked'] / max(wall, 1e-9):.0f} scans/s, detector in "
          f"{pipe.detector.precision}); odometry: {odometry_source(plan)}; "
          f"dropped/reset: {dropped or 'none'}{f'; noted: {noted}' if noted else ''} "
          f"-> {args.out}", file=summary_stream(args.out, args.jsonl))
    return 0


if __name__ == "__main__":
    sys.exit(main())
