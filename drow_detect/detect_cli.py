"""`drow-detect`: run the DROW detector over a DROW-format folder or an MCAP log.

Writes one JSON line per scan (seq, stamp, frame id, detections in the laser frame) and, with
``--plot DIR``, PNG drawings of some scans with their detections (and annotations, if known).
With ``--poses`` each line also carries the laser's pose in odom at the scan's stamp (the input's
odometry composed with the laser mount), which `drow-track` needs to track a moving robot.
"""

from __future__ import annotations

import argparse
import logging
import sys
from itertools import chain, islice
from pathlib import Path
from typing import Iterator

from tqdm import tqdm

import numpy as np

from drow_detect.cli_options import (add_temporal_arguments, apply_temporal_arguments,
                                      at_least_one)
from drow_detect.config import DetectorConfig
from drow_detect.data.drow_dataset import CSV_SUFFIX, read_recording, read_split
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.sources import scan_streams, stream_inputs
from drow_detect.detections_io import ScanDetections, dumps_line
from drow_detect.detector import Detector
from drow_detect.outputs import (atomic_output, check_output_file, check_output_folder, one_line,
                                 os_error, summary_stream)
from drow_detect.poses import Pose, compose
from drow_detect.scan import Scan


ScanItem = tuple[Scan, "Annotations | None", "np.ndarray | None", "Pose | None"]
"""A scan, its annotations, a temporal model's input ranges, its odometry (base) pose."""


def iter_scans(path: Path, topic: str | None, config: DetectorConfig | None = None,
               odom_topic: str | None = None, stationary: bool = False,
               with_poses: bool = False) -> Iterator[ScanItem]:
    """Every scan at `path` with its annotations where it has some, for a temporal `config`
    its input ranges (past scans re-projected with the odometry of `path`), and with
    `with_poses` (or a temporal `config`) its odometry pose: the robot base's at the scan's
    stamp (the origin throughout when `stationary`); None otherwise."""
    if config is not None and config.temporal.scans > 1:
        for stream in scan_streams(path, True, topic, odom_topic, stationary=stationary):
            poses: dict[int, Pose] = {}

            def noted(items: Iterator) -> Iterator:
                for scan, pose, ann in items:
                    poses[id(scan)] = pose
                    yield scan, pose, ann

            for scan, ann, ch in stream_inputs(noted(stream), config, want=lambda s, a: True):
                yield scan, ann, ch, poses.pop(id(scan))
        return
    if with_poses:
        for stream in scan_streams(path, True, topic, odom_topic, stationary=stationary):
            for scan, pose, ann in stream:
                yield scan, ann, None, pose
        return
    if path.suffix == ".mcap":  # with the annotations of this laser's scans (--plot draws them)
        for stream in scan_streams(path, False, topic):
            for scan, _, ann in stream:
                yield scan, ann, None, None
        return
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    if path.is_file() and not path.name.endswith(CSV_SUFFIX):
        raise ValueError(f"{path}: not an input drow-detect reads (a DROW split folder, a "
                         f"<stem>{CSV_SUFFIX} recording or an .mcap log)")
    recordings = ([read_recording(path)] if path.name.endswith(CSV_SUFFIX)
                  else read_split(path))
    for rec in recordings:
        for scan in rec.scans():
            yield scan, rec.annotations.get(scan.seq), None, None  # type: ignore[arg-type]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="drow-detect", description=__doc__)
    p.add_argument("input", type=Path, help="DROW split folder, <stem>.bag.csv, or .mcap log")
    p.add_argument("--out", type=Path, required=True, help="detections JSON Lines file")
    p.add_argument("--model", type=Path, help="checkpoint (default: the shipped model)")
    p.add_argument("--topic", help="LaserScan topic of an MCAP log (needed if it has several)")
    add_temporal_arguments(p)
    p.add_argument("--device", default="cpu", help="cpu (default) or cuda")
    p.add_argument("--batch", type=at_least_one, default=8, help="scans per network call")
    p.add_argument("--plot", type=Path, metavar="DIR", help="write PNGs of scans here")
    p.add_argument("--plot-every", type=at_least_one, default=100, metavar="N",
                   help="with --plot: draw every N-th scan and every annotated one (default 100)")
    p.add_argument("--max-scans", type=at_least_one, help="stop after this many scans")
    p.add_argument("--poses", action="store_true",
                   help="write each line's laser pose in odom at the scan's stamp: the input's "
                        "odometry (a DROW recording's .odom2, an MCAP log's Odometry topic, "
                        "--odom-topic; --stationary: the origin) composed with the laser mount "
                        "(--laser-mount, else the model's temporal.laser_mount), so that "
                        "drow-track can track a moving robot (drow-run also de-skews and reads "
                        "the mounts from /tf)")
    p.add_argument("--all", action="store_true",
                   help="write every detection, also those below their class's operating "
                        "threshold (calibration.thresholds); for PR curves and trackers")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    n = n_det = 0
    try:
        check_output_file(args.out, [args.input, args.model])
        if args.plot:
            check_output_folder(args.plot, [args.input, args.model, args.out])
        detector = apply_temporal_arguments(Detector.load(args.model, device=args.device), args)
        scans = iter_scans(args.input, args.topic, detector.config, args.odom_topic,
                           args.stationary, with_poses=args.poses)
        mount = detector.config.temporal.laser_mount
        if args.max_scans is not None:
            scans = islice(scans, args.max_scans)
        first = next(scans, None)  # open and check the input before creating the output
        if first is None:
            raise ValueError(f"{args.input}: no scans")
        with atomic_output(args.out, [args.input, args.model]) as fp, \
                tqdm(unit="scan", desc="drow-detect") as bar:
            items = ((s, ch, (ann, pose)) for s, ann, ch, pose in chain([first], scans))
            for scan, (ann, pose), dets in detector.stream(items, args.batch):
                dets = dets if args.all else detector.published(dets)
                laser = compose(pose, mount) if args.poses and pose is not None else None
                fp.write(dumps_line(ScanDetections(scan.seq, scan.stamp, scan.frame_id,
                                                   tuple(dets), laser)) + "\n")
                if args.plot and (ann is not None or n % args.plot_every == 0):
                    from drow_detect.plot import plot_detections

                    name = f"{scan.frame_id.strip('/').replace('/', '_')}_{scan.seq:06d}.png"
                    plot_detections(args.plot / name, scan, dets, ann, min_score=0.3)
                n += 1
                n_det += len(dets)
                bar.update(1)
    except (ValueError, RuntimeError) as exc:
        done = (f"; the output is partial: {n} scans written to {args.out}" if n else "")
        print(f"drow-detect: error: {one_line(exc)}{done}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"drow-detect: error: {os_error(exc, args.out)}", file=sys.stderr)
        return 2
    print(f"drow-detect: {n} scans, {n_det} detections -> {args.out}",
          file=summary_stream(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
