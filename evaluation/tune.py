"""Tune the detector's voting hyper-parameters on a validation split (`drow-eval tune`).

The paper tuned T, the class weights w_c and the blur sigma with hyperopt to maximise
``max_T sum_c F1_c(T)`` at 0.5 m on the validation split; here the search is optuna's TPE
sampler (seeded), the network runs once per scan (its outputs are cached), and every trial
re-votes and re-scores with the evaluation package's exact protocol.

Several `--data` paths (DROW splits, MCAP logs) are pooled into one objective. An MCAP log's
evaluation region (`/ground_truth/region`) is honoured as in `drow-eval`: each cached scan keeps
its region, and every trial's detections and the labels outside it are dropped when it is scored
(`EvalFrames.build`, `evaluation.frames.region_keep`), not the votes before voting (a detection
just inside the edge may gather votes from just outside). `--whole-scan` ignores regions.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
from tqdm import tqdm

from drow_detect.outputs import check_output_file
from drow_detect.checkpoint import save_checkpoint
from drow_detect.config import BACKGROUND, CalibrationConfig, VotingConfig
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.region import Region
from drow_detect.data.sources import annotated_inputs, mcap_folder
from drow_detect.cli_options import add_temporal_arguments, apply_temporal_arguments
from drow_detect.detector import Detector
from drow_detect.scan import DROW_ANGLE_INCREMENT
from drow_detect.voting import vote, vote_weight
from evaluation.frames import (DetArrays, EvalFrames, annotated_classes, check_region_frame,
                               read_region)
from evaluation.config import load_evaluation_config
from evaluation.pr import PRCurve, PerClass, match_frames

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CachedScan:
    """One annotated scan's network output: each voting window's predicted centre and softmax,
    and the evaluation region its scoring keeps to (None: the whole scan)."""

    label: str
    annotations: Annotations
    xy: np.ndarray  # (M, 2)
    probs: np.ndarray  # (M, 1 + C)
    region: Region | None = None
    angle_increment: float = DROW_ANGLE_INCREMENT  # of the scan (rad): sets each vote's weight


def cache_outputs(detector: Detector, data: str | Path, batch: int = 16,
                  progress: bool = False, odom_topic: str | None = None,
                  whole_scan: bool = False, stationary: bool = False) -> list[CachedScan]:
    """Run the network once over every annotated scan of `data` (cutouts + network only;
    temporal models read the odometry, of `odom_topic` in an MCAP log). Each scan carries the
    data's evaluation region (`read_region`; None with `whole_scan`), applied at scoring; a
    folder of MCAP logs (no DROW recordings in it) is read log by log, each with its region."""
    logs = mcap_folder(Path(data)) if Path(data).is_dir() else []
    if logs:
        return [cs for f in logs for cs in cache_outputs(detector, f, batch, progress,
                                                         odom_topic, whole_scan,
                                                         stationary)]
    region = None if whole_scan else read_region(data)
    out: list[CachedScan] = []
    triples = list(annotated_inputs(data, detector.config, odom_topic=odom_topic,
                                    stationary=stationary))
    if not triples:
        raise ValueError(f"{data}: no annotated scans to tune on")
    items = ((scan, x, ann) for scan, ann, x in triples)
    for scan, ann, (xy, probs) in tqdm(detector.stream(items, batch, votes=True),
                                       total=len(triples), desc="network", unit="scan",
                                       disable=not progress):
        label = f"{scan.frame_id}:{scan.seq}:{scan.stamp:.6f}"
        out.append(CachedScan(label, ann, xy, probs,
                              check_region_frame(region, scan.frame_id, f"{data}: {label}"),
                              scan.angle_increment))
    return out


def best_common_threshold_f1(curves: dict[str, PRCurve]) -> tuple[float, float]:
    """(max over T of sum_c F1_c(T), that T) for per-class curves sharing one threshold T.

    F1_c(T) uses the detections of class c with score >= T (0 where none or no ground truth).
    """
    cands = np.unique(np.concatenate([c.thresholds for c in curves.values()] + [np.zeros(0)]))
    if cands.size == 0:
        return 0.0, 1.0
    total = np.zeros(cands.size)
    for c in curves.values():
        if c.n_gt == 0 or len(c) == 0:
            continue
        # number of curve points with threshold >= T (thresholds are descending)
        k = np.searchsorted(-c.thresholds, -cands, side="right")
        has = k > 0
        tp = np.where(has, c.tp[np.maximum(k - 1, 0)], 0)
        kept = np.where(has, c.n_kept[np.maximum(k - 1, 0)], 0)
        total += np.where(has, 2.0 * tp / (kept + c.n_gt), 0.0)
    i = int(np.argmax(total))
    return float(total[i]), float(cands[i])


def score_voting(detector: Detector, cached: Sequence[CachedScan], voting: VotingConfig,
                 classes: Sequence[str], radius: float = 0.5, per_class: PerClass = "all"
                 ) -> tuple[float, float]:
    """The tuning objective of one voting configuration: (max_T sum_c F1_c(T), best T).

    F1_c is scored with the evaluation's `per_class` candidates (`evaluation.pr`), inside each
    scan's evaluation region.
    """
    ef = voting_frames(detector, cached, voting, classes)
    matches = match_frames(ef, (radius,), per_class)
    return best_common_threshold_f1({c: matches[c].curve(radius) for c in classes})


def voting_frames(detector: Detector, cached: Sequence[CachedScan], voting: VotingConfig,
                  classes: Sequence[str]) -> EvalFrames:
    """The `EvalFrames` of one voting configuration over the cached scans, each kept to its
    region (labels and detections outside dropped, as `drow-eval` does)."""
    frames = []
    for cs in cached:
        det = detector.to_detections(vote(cs.xy, cs.probs, detector.classes, voting,
                                          vote_weight(cs.angle_increment, voting)))
        frames.append((cs.label, cs.annotations, DetArrays.from_detections(det)))
    return EvalFrames.build(classes, frames, [cs.region for cs in cached])


def tune_voting(detector: Detector, cached: Sequence[CachedScan], trials: int = 60,
                seed: int = 0, radius: float = 0.5, progress: bool = False,
                per_class: PerClass = "all") -> tuple[VotingConfig, list[dict]]:
    """Search T, w_c and sigma with TPE; returns the best voting config and every trial."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    classes = annotated_classes([_Frame(c.annotations) for c in cached], detector.classes)
    base = detector.config.voting
    names = (BACKGROUND, *detector.classes)

    def make(params: dict) -> VotingConfig:
        weights = {n: params[f"w_{n}"] for n in names}
        return base.model_copy(update={"threshold": params["threshold"],
                                       "class_weights": weights,
                                       "blur_sigma": params["blur_sigma"]})

    history: list[dict] = []

    def objective(trial: "optuna.Trial") -> float:
        params = {"threshold": trial.suggest_float("threshold", 0.05, 0.95),
                  "blur_sigma": trial.suggest_float("blur_sigma", 0.5, 6.0)}
        for n in names:
            params[f"w_{n}"] = trial.suggest_float(f"w_{n}", 0.05, 1.0)
        value, t_best = score_voting(detector, cached, make(params), classes, radius, per_class)
        history.append({"trial": trial.number, "objective": value, "best_T": t_best, **params})
        return value

    study = optuna.create_study(direction="maximize",
                                sampler=optuna.samplers.TPESampler(seed=seed))
    base_params = {"threshold": base.threshold, "blur_sigma": base.blur_sigma,
                   **{f"w_{n}": base.class_weights[n] for n in names}}
    study.enqueue_trial(base_params)  # the current (paper) values are trial 0
    bar = tqdm(total=trials, desc="tuning", unit="trial", disable=not progress)
    study.optimize(objective, n_trials=trials,
                   callbacks=[lambda s, t: (bar.update(1),
                                            bar.set_postfix(best=f"{s.best_value:.3f}"))])
    bar.close()
    return make(study.best_params), history


@dataclass(frozen=True)
class _Frame:
    annotations: Annotations


def main(argv: Sequence[str] | None = None) -> int:
    """`drow-eval tune --model CKPT --data VAL [VAL ...] --out TUNED.pt [--trials N] [--seed S]`."""
    p = argparse.ArgumentParser(prog="drow-eval tune", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, required=True, help="checkpoint to tune")
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="validation split(s) or MCAP log(s); several are pooled into one "
                        "objective")
    p.add_argument("--whole-scan", action="store_true",
                   help="ignore MCAP evaluation regions (/ground_truth/region) and score the "
                        "whole scan")
    p.add_argument("--out", type=Path, required=True, help="checkpoint with the tuned voting")
    p.add_argument("--trials", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--radius", type=float, default=0.5, help="matching radius (m)")
    p.add_argument("--config", type=Path, default=None,
                   help="evaluation YAML whose per_class protocol scores F1_c "
                        "(default: config/evaluation.yaml)")
    add_temporal_arguments(p)
    p.add_argument("-q", "--quiet", action="store_true")
    args = p.parse_args(list(argv) if argv is not None else None)
    try:
        check_output_file(args.out, [args.model, *args.data, args.config])
        check_output_file(args.out.with_suffix(".tuning.json"), [args.model, *args.data])
        per_class = load_evaluation_config(args.config).per_class
        detector = apply_temporal_arguments(Detector.load(args.model), args)
        if detector.config.calibration != CalibrationConfig():
            # the calibration was fitted to the old voting's scores: tune on the raw scores and
            # write the checkpoint without it (fit it again with drow-eval calibrate)
            log.warning("%s: its calibration is dropped, since it fits the old voting; run "
                        "drow-eval calibrate on the tuned checkpoint", args.model)
            detector = detector.with_calibration(CalibrationConfig())
        t0 = time.perf_counter()
        cached, per_data = [], []
        for d in args.data:
            got = cache_outputs(detector, d, progress=not args.quiet,
                                odom_topic=args.odom_topic, whole_scan=args.whole_scan,
                                stationary=args.stationary)
            cached += got
            regions = list({id(cs.region): cs.region for cs in got if cs.region}.values())
            shapes = [{"frame_id": r.frame_id, "vertices": int(len(r.polygon))} for r in regions]
            per_data.append({"data": str(d), "scans": len(got),
                             "region": shapes[0] if len(shapes) == 1 else shapes or None})
        classes = annotated_classes([_Frame(c.annotations) for c in cached], detector.classes)
        before, _ = score_voting(detector, cached, detector.config.voting, classes, args.radius,
                                 per_class)
        voting, history = tune_voting(detector, cached, args.trials, args.seed, args.radius,
                                      progress=not args.quiet, per_class=per_class)
        after, t_best = score_voting(detector, cached, voting, classes, args.radius, per_class)
        final = voting_frames(detector, cached, voting, classes).region
        config = detector.config.model_copy(update={"voting": voting})
        save_checkpoint(args.out, detector.model, config)
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"drow-eval tune: error: {exc}", file=sys.stderr)
        return 2
    report = {"model": str(args.model), "data": [str(d) for d in args.data],
              "sources": per_data, "whole_scan": args.whole_scan,
              "region": None if final is None else final.to_json(),
              "trials": args.trials,
              "seed": args.seed, "radius": args.radius, "classes": list(classes),
              "per_class": per_class,
              "objective_before": before, "objective_after": after, "best_T": t_best,
              "voting": voting.model_dump(mode="json"), "history": history,
              "seconds": time.perf_counter() - t0}
    args.out.with_suffix(".tuning.json").write_text(json.dumps(report, indent=1))
    where = ("" if final is None else
             f", inside the evaluation region of {final.n_frames} of {len(cached)} scans")
    print(f"drow-eval tune: max_T sum_c F1_c(T) at {args.radius:g} m over {list(classes)}"
          f"{where}: {before:.4f} -> {after:.4f} ({args.trials} trials, {len(cached)} scans "
          f"from {len(args.data)} data paths); wrote {args.out}")
    return 0
