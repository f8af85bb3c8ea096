"""drow-track: detections JSON Lines in, tracks JSON Lines out.

Lines are read with the one detections reader (`drow_detect.detections_io`). Tracking happens in
the fixed (odom) frame: a line in another frame needs its `pose` (the pose of its frame in odom
at the scan's stamp), which moves its detections into odom here (`drow_detect.poses`); without
one it is an error unless --assume-fixed-frame says the sensor never moved. The tracker
(`drow_track`) takes odom-frame detections only. Detections whose class is not in the configured
class set are an error naming the file and line, unless --drop-unknown-classes is given (then
they are ignored). Every error names the file and the line.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drow_detect.detection import Detection as LaserDetection
from drow_detect.detections_io import (FIXED_FRAME, DetectionsFormatError, ScanDetections,
                                       iter_lines)
from drow_detect.poses import Pose, transform_points
from drow_track.config import TrackerConfig, default_config_path, load_config
from drow_track.io_jsonl import ScanRecord, track_record, write_jsonl
from drow_detect.outputs import OutputError, atomic_output, check_output_file, summary_stream
from drow_track.tracker import Tracker
from drow_track.types import Detection


def to_fixed_frame(dets: Sequence[LaserDetection], pose: Pose | None) -> list[Detection]:
    """Detections of a frame whose pose in the fixed frame is `pose` (None: they are there
    already) as the tracker's detections: ``p' = t + R(phi) p``; a detection without beliefs
    believes in its class."""
    xy = [(d.x, d.y) for d in dets]
    if pose is not None and dets:
        with np.errstate(over="ignore", invalid="ignore"):  # a non-finite result is refused
            xy = [(float(x), float(y)) for x, y in transform_points(pose, xy)]
    return [Detection(x, y, d.score, dict(d.probs) if d.probs else {d.cls: 1.0}, d.cls)
            for (x, y), d in zip(xy, dets)]


def tracker_scan(item: ScanDetections, assume_fixed: bool = False) -> ScanRecord:
    """One read line as the tracker's input, in the fixed frame (ValueError when it cannot be:
    no seq, or another frame without a pose, unless `assume_fixed`)."""
    if item.seq is None:
        raise ValueError("seq must be an integer, got None")
    if item.pose is None and item.frame_id != FIXED_FRAME and not assume_fixed:
        raise ValueError(
            f"detections are in frame '{item.frame_id}' and the line has no 'pose' of that "
            f"frame in '{FIXED_FRAME}'; tracking must happen in the fixed frame (add the pose: "
            f"drow-detect --poses writes it; pass --assume-fixed-frame if the sensor never "
            f"moved; or run the log through drow-run)")
    return ScanRecord(item.seq, item.stamp, item.frame_id,
                      to_fixed_frame(item.detections, item.pose), item.pose)


def iter_detections(path: str | Path, classes: Sequence[str], drop_unknown: bool = False,
                    assume_fixed: bool = False) -> Iterator[ScanRecord]:
    """The scans of a detections file in order, in the fixed frame, streamed: every good line is
    yielded before a bad one raises `DetectionsFormatError` (``file:line: reason``)."""
    for lineno, item in iter_lines(path, classes, drop_unknown, what=""):
        try:
            scan = tracker_scan(item, assume_fixed)
        except ValueError as exc:
            raise DetectionsFormatError(f"{path}:{lineno}: {exc}") from None
        yield scan


def read_detections(path: str | Path, classes: Sequence[str], drop_unknown: bool = False,
                    assume_fixed: bool = False) -> list[ScanRecord]:
    """All scans of a detections file (`iter_detections`)."""
    return list(iter_detections(path, classes, drop_unknown, assume_fixed))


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


def _plot_path(path: str | None, inputs: list[str | None]) -> Path | None:
    """The --plot path, checked before tracking: a format matplotlib writes, not an input."""
    if path is None:
        return None
    out = check_output_file(path, inputs)
    from matplotlib.figure import Figure

    formats = Figure().canvas.get_supported_filetypes()
    if out.suffix.lower().lstrip(".") not in formats:
        raise OutputError(f"{out}: --plot writes an image; use a name ending in one of "
                          f"{', '.join('.' + f for f in sorted(formats))} (e.g. .png)")
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (2 on bad input, config or output)."""
    args = build_parser().parse_args(argv)
    n = 0
    try:
        default = default_config_path()
        config_path = args.config or (default if default.is_file() else None)
        inputs = [args.detections, config_path]
        out = check_output_file(args.out, inputs)
        plot = _plot_path(args.plot, [*inputs, args.out])
        if plot is not None and plot.resolve() == out.resolve():
            raise OutputError(f"{plot}: --plot and --out are the same file")
        cfg = load_config(config_path) if config_path else TrackerConfig()
        if Path(args.detections).is_dir():
            raise ValueError(f"{args.detections}: a folder; give one detections file "
                             f"(drow-detect's JSON Lines)")
        if not Path(args.detections).is_file():
            raise FileNotFoundError(f"{args.detections}: no such detections file")
        scans = iter_detections(args.detections, cfg.classes.names, args.drop_unknown_classes,
                                args.assume_fixed_frame)
        tracker = Tracker(cfg)
        picture = None
        if plot is not None:
            from fusion.plot import RunPicture

            picture = RunPicture(map_label="detections")
        confirmed: set[int] = set()  # public ids (tentative ones are negative)
        with atomic_output(out, inputs) as f:
            for scan in tqdm(scans, desc="tracking", unit="scan", mininterval=1.0,
                             disable=None):
                sensor = scan.pose[:2] if scan.pose is not None else None
                tracks = tracker.step(scan.stamp, scan.detections, args.include_tentative, sensor,
                                      source=scan.frame_id)
                confirmed.update(t.id for t in tracks if t.id > 0)
                rec = track_record(scan.seq, scan.stamp, tracks)
                write_jsonl(f, rec)
                n += 1
                if picture is not None:
                    picture.add_points(np.array([(d.x, d.y) for d in scan.detections]))
                    picture.add_tracks(tracks)
            if n == 0:  # inside: the output is not made
                raise ValueError(f"{args.detections}: no detections lines (an empty file)")
        if tracker.out_of_order:
            print(f"drow-track: refused {tracker.out_of_order} scans that were out of order or "
                  f"repeated a stamp of their frame (their lines repeat the previous tracks)",
                  file=sys.stderr)
        if tracker.clock_resets:
            print(f"drow-track: the clock went back {tracker.clock_resets} time(s) (a run of "
                  f"scans older than the tracker's time, after one stamped far ahead?): "
                  f"tracking began again each time", file=sys.stderr)
        if picture is not None:
            picture.draw(plot, f"{Path(args.detections).name}: {len(picture.paths)} tracks; "
                               f"arrows: 1 s of motion")
    except ValueError as exc:  # ConfigError, DetectionsFormatError, OutputError and bad values
        partial = f"; the output is partial: {n} scans written to {args.out}" if n else ""
        print(f"drow-track: error: {exc}{partial}", file=sys.stderr)
        return 2
    except OSError as exc:
        name = exc.filename if exc.filename is not None else args.out
        reason = exc.strerror or str(exc)
        print(f"drow-track: error: {name}: {reason}" if exc.strerror else
              f"drow-track: error: {reason}", file=sys.stderr)
        return 2
    print(f"drow-track: {n} scans, {len(confirmed)} confirmed tracks -> {args.out}",
          file=summary_stream(args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
