"""`drow-eval`: the paper's precision/recall protocol on annotated scans, with a report.

Main form::

    drow-eval --data PATH --out DIR [--model CKPT | --detections FILE_OR_DIR] [--config YAML]

PATH is a DROW-format split folder or an MCAP log with annotation topics. Detections come from
`drow-detect`'s JSON Lines (`--detections`) or from running a checkpoint (`--model`; without
either, the shipped default model). Writes DIR/metrics.json, DIR/report.md and PNG figures.

An MCAP log's evaluation region (`/ground_truth/region`) is honoured: labels and detections
outside it are dropped before matching (`evaluation.frames.region_keep`), and metrics.json /
report.md say so; `--whole-scan` ignores it (for comparison). DROW folders have no region.

Further forms are subcommands, ``drow-eval NAME ...``, registered in `SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from drow_detect.outputs import check_output_folder, report_errors
from drow_detect.cli_options import add_temporal_arguments, apply_temporal_arguments
from drow_detect.data.sources import mcap_folder
from drow_detect.yaml_config import config_from_mapping
from evaluation.config import load_evaluation_config
from evaluation.frames import (AnnotatedFrame, EvalDataError, EvalFrames, annotated_classes,
                               check_region_frame, detection_files, drow_frames, drow_recordings,
                               drow_scans, is_mcap, join_by_stamp, join_drow, mcap_frames,
                               mcap_inputs, mcap_scans, read_detection_lines, read_region,
                               pooled, run_detector)
from evaluation.calibrate import (at_thresholds, calibration_markdown, plot_reliability,
                                  reliability)
from evaluation.plots import write_plots
from evaluation.report import evaluate, metrics, report_markdown, write_metrics

log = logging.getLogger("drow-eval")



def _lazy(module: str) -> Callable[[list[str]], int]:
    """The handler of a subcommand whose module (torch, optuna, simulation) is imported only
    when the subcommand runs, so that scoring a detections file never needs them."""

    def handler(argv: list[str]) -> int:
        return importlib.import_module(module).main(argv)

    return handler


SUBCOMMANDS: dict[str, Callable[[list[str]], int]] = {
    "tune": _lazy("evaluation.tune"),             # tunes the voting (needs torch and optuna)
    "ablations": _lazy("evaluation.ablations"),   # trains networks
    "visibility": _lazy("evaluation.visibility"),  # simulates and detects
    "calibrate": _lazy("evaluation.calibrate"),   # runs the detector
    "negatives": _lazy("evaluation.negatives"),   # runs the detector
    "realstats": _lazy("evaluation.real_stats"),  # reads many logs
    "compare": _lazy("evaluation.compare"),       # runs the detector and the pipeline
    "calibrate-tracks": _lazy("evaluation.track_calibration"),  # runs the pipeline
    "static-tracks": _lazy("evaluation.static_tracks"),  # reads a tracks file
}
"""name -> handler(argv) of `drow-eval NAME ...` forms."""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="drow-eval",
        description="Single-scan precision/recall evaluation (DROW protocol): PR curves, AP, "
                    "peak-F1 and EER per class and class-agnostic at several match radii, "
                    "precision/recall against distance; writes metrics.json, report.md, PNGs.",
        epilog=("other forms: drow-eval " + " | ".join(sorted(SUBCOMMANDS)) + " ...")
        if SUBCOMMANDS else None)
    p.add_argument("--data", required=True, type=Path,
                   help="DROW-format split folder, or an MCAP log with annotation topics")
    p.add_argument("--out", required=True, type=Path, help="output folder (created)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--model", type=Path, default=None,
                     help="detector checkpoint to run on the annotated scans "
                          "(default when --detections is not given: the shipped model)")
    src.add_argument("--detections", type=Path, default=None,
                     help="drow-detect JSON Lines file, or a folder of *.jsonl files")
    p.add_argument("--config", type=Path, default=None,
                   help="evaluation YAML (default: config/evaluation.yaml)")
    p.add_argument("--classes", nargs="+", default=None,
                   help="classes to evaluate (default: config; with a model, its classes)")
    p.add_argument("--threshold", type=float, default=None,
                   help="score threshold of the distance figures (default: peak-F1 threshold)")
    p.add_argument("--scan-topic", default=None,
                   help="MCAP LaserScan topic to run the model on (default: all of them)")
    p.add_argument("--whole-scan", action="store_true",
                   help="ignore the MCAP log's evaluation region (/ground_truth/region) and score "
                        "labels and detections over the whole scan (outside the region nothing "
                        "is labelled, so people there count as false positives)")
    p.add_argument("--decimate", type=int, default=1, metavar="K",
                   help="run the model on every K-th beam of each scan (phase cycling with the "
                        "scan): the same annotated scans as a laser K times coarser sees them, "
                        "with each person as sparse as one K times as far (single-scan models)")
    add_temporal_arguments(p)
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    return p


def build_frames(data: Path, frames: list[AnnotatedFrame], dets, classes: tuple[str, ...],
                 whole_scan: bool = False) -> EvalFrames:
    """`EvalFrames` of annotated `frames` of `data` and their detections, restricted to the
    data's evaluation region (if any) unless `whole_scan`, which only counts what lies outside
    (on the frames of the region's laser)."""
    region = read_region(data)
    regions = []
    for fr in frames:
        try:
            regions.append(check_region_frame(region, fr.frame_id, f"{data}: {fr.label}"))
        except EvalDataError:
            if not whole_scan:
                raise
            regions.append(None)
    return EvalFrames.build(classes, ((f.label, f.annotations, d) for f, d in zip(frames, dets)),
                            regions, apply_region=not whole_scan)


def detector_frames(detector, data: Path, cfg, wanted: tuple[str, ...] | None = None,
                    scan_topic: str | None = None, progress: bool = False,
                    odom_topic: str | None = None, whole_scan: bool = False,
                    stationary: bool = False, decimate: int = 1) -> EvalFrames:
    """Annotated frames of `data` with the detections `detector` computes on their scans.

    `wanted` defaults to the configured classes the detector knows. The data's evaluation region
    is applied unless `whole_scan`. `decimate` K > 1: the detector sees every K-th beam of each
    scan (`Scan.decimated`, phase = frame index mod K), the labels stay as they are.
    """
    tol = cfg.stamp_tolerance_s
    if decimate > 1 and detector.temporal:  # before reading anything
        raise EvalDataError(f"{data}: --decimate works with single-scan models only (the "
                            f"temporal inputs are cut from full scans)")
    mcap = is_mcap(data)
    recordings = None if mcap else drow_recordings(data)
    frames = mcap_frames(data) if mcap else drow_frames(recordings)
    if wanted is None:
        wanted = tuple(c for c in cfg.classes if c in detector.classes)
    temporal = detector.config if detector.temporal else None
    if mcap:
        found = mcap_scans(data, frames, tol, scan_topic)
        inputs = (mcap_inputs(data, found, temporal, scan_topic, odom_topic, stationary)
                  if temporal
                  else [None] * len(found))
        scans = list(zip(found, inputs))
    else:
        scans = drow_scans(recordings, frames, temporal)
    if decimate > 1:
        scans = _decimated(data, scans, decimate)
    dets = run_detector(detector, scans, len(frames), cfg.detector_batch_scans,
                        progress=progress)
    classes = annotated_classes(frames, wanted)
    return build_frames(data, frames, dets, classes, whole_scan)


def _decimated(data: Path, scans, k: int):
    """Each (scan, inputs) with every k-th beam of the scan (phase: its index mod k); a scan
    too short for that is an error naming `data`."""
    for i, (s, x) in enumerate(scans):
        try:
            yield s.decimated(k, i % k), x
        except ValueError as exc:
            raise EvalDataError(f"{data}: scan {i} (stamp {s.stamp:.6f}): {exc}") from None


def load_frames(args: argparse.Namespace, cfg) -> tuple[EvalFrames, str, dict[str, float]]:
    """Annotated frames with their detections, a description of where detections came from, and
    the model's operating thresholds (`calibration.thresholds`; none for detection files)."""
    wanted = tuple(args.classes) if args.classes else None
    if args.detections is None:
        from drow_detect.detector import Detector  # lazily: only this path needs torch
        detector = apply_temporal_arguments(Detector.load(args.model), args)
        source = str(args.model) if args.model is not None else "default model"
        if args.decimate > 1:
            source += f" on 1 beam in {args.decimate}"
        calibration = getattr(getattr(detector, "config", None), "calibration", None)
        thresholds = dict(calibration.thresholds) if calibration is not None else {}
        logs = mcap_folder(args.data) if args.data.is_dir() else []
        parts = [detector_frames(detector, d, cfg, wanted, args.scan_topic,
                                 progress=not args.quiet, odom_topic=args.odom_topic,
                                 stationary=args.stationary, whole_scan=args.whole_scan,
                                 decimate=args.decimate)
                 for d in (logs or [args.data])]
        return pooled(parts), source, thresholds
    if args.data.is_dir() and mcap_folder(args.data):
        raise EvalDataError(f"{args.data}: a folder of MCAP logs is scored with --model (the "
                            f"detector runs on each log); pass one log with --detections")
    mcap = is_mcap(args.data)
    frames = mcap_frames(args.data) if mcap else drow_frames(drow_recordings(args.data))
    source = ", ".join(str(f) for f in detection_files(args.detections))
    lines = read_detection_lines(args.detections)
    tol = cfg.stamp_tolerance_s
    dets = join_by_stamp(frames, lines, tol) if mcap else join_drow(frames, lines, tol)
    classes = annotated_classes(frames, wanted or cfg.classes)
    return build_frames(args.data, frames, dets, classes, args.whole_scan), source, {}


def run(args: argparse.Namespace) -> int:
    check_output_folder(args.out, [args.data, args.model, args.detections, args.config])
    if args.decimate < 1:
        raise EvalDataError(f"--decimate {args.decimate}: give K >= 1 (1: every beam)")
    if args.decimate > 1 and args.detections is not None:
        raise EvalDataError("--decimate runs the model on fewer beams; detections from a file "
                            "were made on whole scans")
    cfg = load_evaluation_config(args.config)
    overrides = cfg.model_dump(mode="json")
    if args.threshold is not None:
        overrides["distance"]["threshold"] = args.threshold
    if args.classes:
        overrides["classes"] = list(args.classes)
    cfg = config_from_mapping(type(cfg), overrides, "command line")
    t0 = time.perf_counter()
    frames, source, thresholds = load_frames(args, cfg)
    t1 = time.perf_counter()
    result = evaluate(frames, cfg)
    t2 = time.perf_counter()
    args.out.mkdir(parents=True, exist_ok=True)
    m = metrics(result, str(args.data), source)
    rel = reliability(frames, cfg.headline_radius)
    m["reliability"] = rel
    ops = None
    if thresholds:
        ops = at_thresholds(frames, thresholds, cfg.headline_radius)
        m["operating_point"] = ops
    write_metrics(args.out / "metrics.json", m)
    plots = {} if args.no_plots else write_plots(result, args.out)
    if not args.no_plots:
        plot_reliability(args.out / "reliability.png", {args.data.name: rel})
    (args.out / "report.md").write_text(report_markdown(result, m, plots)
                                        + calibration_markdown(rel, ops))
    head = m[f"radius_{cfg.headline_radius:g}"]["agnostic"]
    if not args.quiet:
        where = ("" if frames.region is None else
                 " inside the evaluation region" if frames.region.applied else
                 " over the whole scan (region ignored)")
        per_class = ", ".join(
            f"{c} {_three(m[f'radius_{cfg.headline_radius:g}'][c]['ap'])}"
            for c in result.classes)
        print(f"drow-eval: {result.n_frames} frames, loading {t1 - t0:.1f} s, evaluation "
              f"{t2 - t1:.2f} s; agnostic at {cfg.headline_radius:g} m{where}: AP "
              f"{_three(head['ap'])}, peak-F1 {_three(head['peak_f1'])}, EER "
              f"{_three(head['eer'])}; AP by class: {per_class}; wrote {args.out}")
    return 0


def _three(v: float | None) -> str:
    """A metric for the summary line, to three decimals (metrics.json keeps every digit)."""
    return "-" if v is None else f"{v:.3f}"


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SUBCOMMANDS:
        return SUBCOMMANDS[argv[0]](argv[1:])
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(name)s: %(message)s")
    return report_errors("drow-eval", lambda: run(args), args.out)


if __name__ == "__main__":
    sys.exit(main())
