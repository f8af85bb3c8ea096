"""Tune the detector's voting hyper-parameters on a validation split (`drow-eval tune`).

The paper tuned T, the class weights w_c and the blur sigma with hyperopt to maximise
``max_T sum_c F1_c(T)`` at 0.5 m on the validation split; here the search is optuna's TPE
sampler (seeded), the network runs once per scan (its outputs are cached), and every trial
re-votes and re-scores with the evaluation package's exact protocol.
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

from drow_detect.checkpoint import save_checkpoint
from drow_detect.config import BACKGROUND, VotingConfig
from drow_detect.data.ground_truth import Annotations
from drow_detect.data.sources import annotated_inputs
from drow_detect.cli_options import add_temporal_arguments, apply_temporal_arguments
from drow_detect.detector import Detector
from drow_detect.voting import vote
from evaluation.frames import DetArrays, EvalFrames, annotated_classes
from evaluation.config import load_evaluation_config
from evaluation.pr import PRCurve, PerClass, match_frames

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CachedScan:
    """One annotated scan's network output: each voting window's predicted centre and softmax."""

    label: str
    annotations: Annotations
    xy: np.ndarray  # (M, 2)
    probs: np.ndarray  # (M, 1 + C)


def cache_outputs(detector: Detector, data: str | Path, batch: int = 16,
                  progress: bool = False, odom_topic: str | None = None) -> list[CachedScan]:
    """Run the network once over every annotated scan of `data` (cutouts + network only;
    temporal models read the odometry, of `odom_topic` in an MCAP log)."""
    out: list[CachedScan] = []
    triples = list(annotated_inputs(data, detector.config, odom_topic=odom_topic))
    if not triples:
        raise ValueError(f"{data}: no annotated scans to tune on")
    for start in tqdm(range(0, len(triples), batch), desc="network", unit="batch",
                      disable=not progress):
        chunk = triples[start:start + batch]
        inputs = [x for _, _, x in chunk] if detector.temporal else None
        for (scan, ann, _), (xy, probs) in zip(chunk, detector.votes([s for s, _, _ in chunk],
                                                                      inputs)):
            out.append(CachedScan(f"{scan.frame_id}:{scan.seq}:{scan.stamp:.6f}", ann, xy, probs))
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

    F1_c is scored with the evaluation's `per_class` candidates (`evaluation.pr`).
    """
    frames = []
    for cs in cached:
        det = detector.to_detections(vote(cs.xy, cs.probs, detector.classes, voting))
        frames.append((cs.label, cs.annotations, DetArrays.from_detections(det)))
    ef = EvalFrames.build(classes, frames)
    matches = match_frames(ef, (radius,), per_class)
    return best_common_threshold_f1({c: matches[c].curve(radius) for c in classes})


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
    """`drow-eval tune --model CKPT --data VAL --out TUNED.pt [--trials N] [--seed S]`."""
    p = argparse.ArgumentParser(prog="drow-eval tune", description=__doc__)
    p.add_argument("--model", type=Path, required=True, help="checkpoint to tune")
    p.add_argument("--data", type=Path, required=True, help="validation split or MCAP log")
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
        per_class = load_evaluation_config(args.config).per_class
        detector = apply_temporal_arguments(Detector.load(args.model), args)
        t0 = time.perf_counter()
        cached = cache_outputs(detector, args.data, progress=not args.quiet,
                               odom_topic=args.odom_topic)
        classes = annotated_classes([_Frame(c.annotations) for c in cached], detector.classes)
        before, _ = score_voting(detector, cached, detector.config.voting, classes, args.radius,
                                 per_class)
        voting, history = tune_voting(detector, cached, args.trials, args.seed, args.radius,
                                      progress=not args.quiet, per_class=per_class)
        after, t_best = score_voting(detector, cached, voting, classes, args.radius, per_class)
        config = detector.config.model_copy(update={"voting": voting})
        save_checkpoint(args.out, detector.model, config)
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"drow-eval tune: error: {exc}", file=sys.stderr)
        return 2
    report = {"model": str(args.model), "data": str(args.data), "trials": args.trials,
              "seed": args.seed, "radius": args.radius, "classes": list(classes),
              "per_class": per_class,
              "objective_before": before, "objective_after": after, "best_T": t_best,
              "voting": voting.model_dump(mode="json"), "history": history,
              "seconds": time.perf_counter() - t0}
    args.out.with_suffix(".tuning.json").write_text(json.dumps(report, indent=1))
    print(f"drow-eval tune: max_T sum_c F1_c(T) at {args.radius:g} m over {list(classes)}: "
          f"{before:.4f} -> {after:.4f} ({args.trials} trials); wrote {args.out}")
    return 0
