"""Fit score calibration and operating thresholds on tuning data (`drow-eval calibrate`), and
measure calibration (expected calibration error, reliability diagram) anywhere.

    drow-eval calibrate --model CKPT --data TUNE [TUNE ...] --out CALIBRATED.pt

The model runs uncalibrated on every annotated scan of the tuning data (each MCAP log kept to
its evaluation region). Each detection counts for its most probable class only (what a consumer
of `class` reads, `per_class: argmax`) and is a true positive when the optimal per-frame
matching at `--radius` pairs it with a label of that class. Real recordings of a standing robot
add the detections outside their region that sit on static structure, which are false for sure
(`static_negatives`): inside a labelled region there are almost no false positives, and real
false positives (wall ends, door frames) happen outside it. Per class, a logistic map of the
voting score and the class belief is fitted to those outcomes (`drow_detect.calibration`), and
the operating threshold is the peak-F1 point of the calibrated scores on the same data. The
checkpoint is written with its `calibration` section; nothing else changes.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drow_detect.outputs import check_output_file
from drow_detect.calibration import (calibrated, expected_calibration_error, features,
                                     fit_logistic)
from drow_detect.config import CalibrationConfig
from evaluation.frames import EvalFrames, is_mcap, pooled
from evaluation.pr import AGNOSTIC, match_frames, peak_f1, pr_curve

log = logging.getLogger(__name__)


def consumer_view(frames: EvalFrames) -> EvalFrames:
    """The frames as a consumer of `class` and `score` sees them: each detection a candidate of
    its own class only, ranked by its score."""
    cs = np.zeros_like(frames.det_class_score)
    if len(cs):
        cs[np.arange(len(cs)), frames.det_cls] = frames.det_score
    return dataclasses.replace(frames, det_class_score=cs)


def outcomes(frames: EvalFrames, radius: float) -> np.ndarray:
    """(D,) 1 where a detection is a true positive of its own class at `radius`, else 0."""
    view = consumer_view(frames)
    matches = match_frames(view, (radius,), "argmax")
    tp = np.zeros(len(frames.det_score), dtype=np.int8)
    for c in frames.classes:
        m = matches[c]
        tp[m.det_index] = m.gains[0]
    return tp


def own_belief(frames: EvalFrames) -> np.ndarray:
    """(D,) each detection's belief in its own class (class score / score)."""
    if not len(frames.det_score):
        return np.zeros(0)
    own = frames.det_class_score[np.arange(len(frames.det_score)), frames.det_cls]
    return np.where(frames.det_score > 0, own / np.where(frames.det_score > 0,
                                                         frames.det_score, 1.0), 0.0)


def peak_point(curve) -> dict | None:
    """The peak-F1 point of a PR curve (threshold, F1, precision, recall, ground truth), or None
    without a true positive."""
    f1, k = peak_f1(curve)
    if k is None:
        return None
    return {"threshold": float(curve.thresholds[k]), "f1": f1,
            "precision": float(curve.precision[k]), "recall": float(curve.recall[k]),
            "n_gt": curve.n_gt}


def operating_thresholds(frames: EvalFrames, radius: float) -> dict[str, dict]:
    """Per class the peak-F1 point of the consumer's view: threshold, precision, recall, F1."""
    matches = match_frames(consumer_view(frames), (radius,), "argmax")
    points = {c: peak_point(matches[c].curve(radius)) for c in frames.classes}
    return {c: p for c, p in points.items() if p is not None}


def agnostic_outcomes(frames: EvalFrames, radius: float) -> np.ndarray:
    """(D,) 1 where a detection matches a labelled object of any class at `radius`, else 0."""
    m = match_frames(frames, (radius,), "all")[AGNOSTIC]
    tp = np.zeros(len(frames.det_score), dtype=np.int8)
    tp[m.det_index] = m.gains[0]
    return tp


def reliability(frames: EvalFrames, radius: float, bins: int = 10, agnostic: bool = False
                ) -> dict:
    """Expected calibration error and the reliability bins of the detections' scores: right
    is a true positive of the detection's own class, or with `agnostic` of any class (what a
    track's existence confidence claims)."""
    tp = agnostic_outcomes(frames, radius) if agnostic else outcomes(frames, radius)
    ece, rows = expected_calibration_error(frames.det_score, tp, bins)
    per_class = {}
    for ci, c in enumerate(frames.classes):
        m = frames.det_cls == ci
        if m.any():
            e, _ = expected_calibration_error(frames.det_score[m], tp[m], bins)
            per_class[c] = {"ece": e, "n": int(m.sum()), "true_positive_share": float(tp[m].mean())}
    return {"radius": radius, "ece": ece, "bins": rows, "per_class": per_class,
            "n_detections": int(len(tp))}


def plot_reliability(path: Path, curves: dict[str, dict],
                     ylabel: str = "share that are true positives of their class") -> Path:
    """Reliability diagram: share of true positives against mean score per bin, one line per
    data set, with the diagonal of perfect calibration."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot([0, 1], [0, 1], "k--", lw=1, label="perfect")
    for name, rel in curves.items():
        pts = [(b["mean_score"], b["accuracy"]) for b in rel["bins"] if b["n"]]
        if pts:
            x, y = zip(*pts)
            ax.plot(x, y, "o-", label=f"{name} (ECE {rel['ece']:.3f}, {rel['n_detections']} dets)")
    ax.set_xlabel("score (mean per bin)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"reliability at {next(iter(curves.values()))['radius']:g} m" if curves else "")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


@dataclass(frozen=True)
class Negatives:
    """Detections known to be false: raw score, own-class belief and class name of each."""

    score: np.ndarray
    belief: np.ndarray
    cls: tuple[str, ...]

    @classmethod
    def empty(cls) -> "Negatives":
        return cls(np.zeros(0), np.zeros(0), ())

    def __add__(self, other: "Negatives") -> "Negatives":
        return Negatives(np.r_[self.score, other.score], np.r_[self.belief, other.belief],
                         self.cls + other.cls)


def static_negatives(detector, path: Path, near_m: float = 0.35, clear_m: float = 0.6,
                     tolerance_m: float = 0.08, min_static_share: float = 0.5) -> Negatives:
    """Detections outside a stationary recording's region that sit on static structure.

    Outside the region nothing is labelled, but a detection whose nearby returns (within
    `near_m`) all come from structure that stays put through the recording, with no moving
    return within `clear_m`, is a false positive for sure: a wall end, a door frame, a table leg.
    In-region labels alone hold almost no false positives, so without these a calibration would
    believe every real detection. Logs without a region give none."""
    from scipy.spatial import cKDTree

    from drow_detect.data.mcap_io import McapLog
    from drow_detect.data.sources import annotated_scans
    from drow_detect.real_windows import static_model

    if not is_mcap(path):
        return Negatives.empty()
    region = McapLog(path).region()
    if region is None:
        return Negatives.empty()
    scans = [scan for scan, _ in annotated_scans(path)]
    model = static_model(scans, tolerance_m, min_static_share, str(path))
    score, belief, names = [], [], []
    for start in range(0, len(scans), 32):
        chunk = scans[start:start + 32]
        for scan, dets in zip(chunk, detector.detect_batch(chunk)):
            if not dets:
                continue
            xy = np.array([[d.x, d.y] for d in dets])
            outside = ~region.contains(xy)
            if not outside.any():
                continue
            pts = scan.points(only_valid=False)
            static = model.is_static(scan)
            moving = scan.valid & ~static
            tree_static = cKDTree(pts[static]) if static.any() else None
            tree_moving = cKDTree(pts[moving]) if moving.any() else None
            for d, p, out in zip(dets, xy, outside):
                if not out or tree_static is None:
                    continue
                if not tree_static.query_ball_point(p, near_m, return_length=True):
                    continue
                if tree_moving is not None and tree_moving.query_ball_point(
                        p, clear_m, return_length=True):
                    continue
                total = sum(d.probs.values())
                score.append(d.score)
                belief.append(d.probs.get(d.cls, 0.0) / total if total > 0 else 0.0)
                names.append(d.cls)
    return Negatives(np.array(score), np.array(belief), tuple(names))


def source_weights(parts: Sequence[EvalFrames], negatives: Sequence[Negatives]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per detection of the pooled `parts` (and of their pooled `negatives`, one `Negatives`
    per part), a weight that gives every part the same total weight within each class: a
    small real tuning file then counts as much as a large simulated split. Mean weight 1."""
    if len(parts) != len(negatives):
        raise ValueError(f"{len(parts)} parts, {len(negatives)} negative sets")
    names = [[p.classes[i] for i in p.det_cls] for p in parts]
    counts = [dict.fromkeys(p.classes, 0) for p in parts]
    for k, (n, neg) in enumerate(zip(names, negatives)):
        for c in [*n, *neg.cls]:
            counts[k][c] = counts[k].get(c, 0) + 1
    total = {c: sum(cnt.get(c, 0) for cnt in counts) for c in parts[0].classes}
    having = {c: sum(1 for cnt in counts if cnt.get(c, 0)) for c in total}

    def w(c: str, k: int) -> float:
        return total[c] / (having[c] * counts[k][c])

    det_w = np.array([w(c, k) for k, n in enumerate(names) for c in n], dtype=np.float64)
    neg_w = np.array([w(c, k) for k, neg in enumerate(negatives) for c in neg.cls],
                     dtype=np.float64)
    return det_w, neg_w


def fit_calibration(frames: EvalFrames, classes: Sequence[str], radius: float,
                    negatives: Negatives | None = None, min_positives: int = 10,
                    weights: tuple[np.ndarray, np.ndarray] | None = None
                    ) -> dict[str, tuple[float, float, float]]:
    """Per class (a, b, c) fitted on the frames' uncalibrated detections (see module doc) and
    the known false positives `negatives`; a class with fewer than `min_positives` true
    positives or no false positive is left out. `weights`: per detection and per negative
    (`source_weights`); None: every detection counts the same."""
    negatives = negatives if negatives is not None else Negatives.empty()
    tp = outcomes(frames, radius)
    x = features(frames.det_score, own_belief(frames))
    x_neg = features(negatives.score, negatives.belief)
    out = {}
    for ci, c in enumerate(frames.classes):
        if c not in classes:
            continue
        m = frames.det_cls == ci
        mn = np.array([n == c for n in negatives.cls], dtype=bool)
        xs = np.concatenate([x[m], x_neg[mn]])
        ys = np.concatenate([tp[m], np.zeros(int(mn.sum()), np.int8)])
        ws = None if weights is None else np.concatenate([weights[0][m], weights[1][mn]])
        pos = int(ys.sum())
        if pos < min_positives or pos == len(ys):
            log.warning("class %s: %d true positives of %d detections; left uncalibrated",
                        c, pos, len(ys))
            continue
        out[c] = fit_logistic(xs, ys, weight=ws)
    return out


def thresholds_with_negatives(frames: EvalFrames, negatives: Negatives, classes: Sequence[str],
                              cal: CalibrationConfig, radius: float) -> dict[str, dict]:
    """`operating_thresholds` of the calibrated frames with the known false positives added."""
    cal_frames = apply_calibration(frames, classes, cal)
    if not len(negatives.score):
        return operating_thresholds(cal_frames, radius)
    view = consumer_view(cal_frames)
    matches = match_frames(view, (radius,), "argmax")
    k = np.array([list(classes).index(n) for n in negatives.cls], dtype=np.intp)
    q_neg = calibrated(negatives.score, negatives.belief, k, classes, cal)
    out = {}
    for c in cal_frames.classes:
        m = matches[c]
        extra = q_neg[np.array([n == c for n in negatives.cls], dtype=bool)]
        point = peak_point(pr_curve(np.r_[m.scores, extra],
                                    np.r_[m.gains[0], np.zeros(len(extra), np.int8)], m.n_gt))
        if point is not None:
            out[c] = {**point, "known_false_positives": int(len(extra))}
    return out


def apply_calibration(frames: EvalFrames, classes: Sequence[str], cal: CalibrationConfig
                      ) -> EvalFrames:
    """The frames with every detection's score replaced by its calibrated score (class
    beliefs unchanged), as a calibrated detector would have produced them."""
    own = own_belief(frames)
    cls_names = list(frames.classes)
    # `calibrated` indexes classes by the detector's order; map the frames' classes to names
    k = np.array([list(classes).index(cls_names[i]) for i in frames.det_cls], dtype=np.intp)
    return rescored(frames, calibrated(frames.det_score, own, k, classes, cal))


def rescored(frames: EvalFrames, score: np.ndarray) -> EvalFrames:
    """`frames` with new detection scores, each class score keeping its share of the score."""
    frac = np.divide(frames.det_class_score, frames.det_score[:, None],
                     out=np.zeros_like(frames.det_class_score),
                     where=frames.det_score[:, None] > 0)
    return dataclasses.replace(frames, det_score=score, det_class_score=score[:, None] * frac)


def at_thresholds(frames: EvalFrames, thresholds: dict[str, float], radius: float
                  ) -> dict[str, dict]:
    """Per class precision and recall of the consumer's view at the given score thresholds."""
    view = consumer_view(frames)
    matches = match_frames(view, (radius,), "argmax")
    out = {}
    for c in frames.classes:
        m = matches[c]
        t = float(thresholds.get(c, 0.0))
        keep = m.scores >= t
        tp = int(m.gains[0][keep].sum())
        kept = int(keep.sum())
        out[c] = {"threshold": t, "precision": tp / kept if kept else None,
                  "recall": tp / m.n_gt if m.n_gt else None, "n_gt": m.n_gt, "n_kept": kept}
    return out


def calibration_markdown(rel: dict, ops: dict[str, dict] | None) -> str:
    """The report's section on calibration and the operating thresholds."""
    lines = ["", "## Calibration", "",
             f"Expected calibration error of the scores at {rel['radius']:g} m (each detection "
             f"for its own class): **{rel['ece']:.3f}** over {rel['n_detections']} detections.",
             ""]
    if rel["per_class"]:
        lines += ["| class | ECE | detections | share true positive |", "|---|---|---|---|"]
        lines += [f"| {c} | {v['ece']:.3f} | {v['n']} | {v['true_positive_share']:.3f} |"
                  for c, v in rel["per_class"].items()]
    if ops:
        lines += ["", "At the model's operating thresholds:", "",
                  "| class | threshold | precision | recall | ground truth |", "|---|---|---|---|---|"]
        fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
        lines += [f"| {c} | {o['threshold']:.3f} | {fmt(o['precision'])} | {fmt(o['recall'])} | "
                  f"{o['n_gt']} |" for c, o in ops.items()]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="drow-eval calibrate", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=Path, required=True, help="checkpoint to calibrate")
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="tuning data: DROW split folders or MCAP logs with annotations (pooled)")
    p.add_argument("--out", type=Path, required=True, help="calibrated checkpoint to write")
    p.add_argument("--radius", type=float, default=0.5, help="matching radius (m)")
    p.add_argument("--config", type=Path, default=None, help="evaluation YAML")
    p.add_argument("--no-static-negatives", action="store_true",
                   help="fit on the labelled region only, without the detections on static "
                        "structure outside it (known false positives)")
    p.add_argument("--balance-sources", action="store_true",
                   help="weigh every --data source equally within each class (a small real "
                        "tuning file then counts as much as a large simulated split)")
    p.add_argument("-q", "--quiet", action="store_true")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(name)s: %(message)s")
    from drow_detect.checkpoint import save_checkpoint  # lazily: needs torch
    from drow_detect.detector import Detector
    from evaluation.cli import detector_frames
    from evaluation.config import load_evaluation_config

    try:
        for side in (args.out, args.out.with_suffix(".calibration.json"),
                     args.out.with_suffix(".reliability.png")):
            check_output_file(side, [args.model, *args.data, args.config])
        cfg = load_evaluation_config(args.config)
        detector = Detector.load(args.model)
        raw = detector.with_calibration(CalibrationConfig())
        classes = detector.classes
        parts = [detector_frames(raw, d, cfg, tuple(classes), progress=not args.quiet)
                 for d in args.data]
        for d, f in zip(args.data, parts):
            if f.classes != tuple(classes):
                raise ValueError(f"{d}: annotates {list(f.classes)}; calibration needs every "
                                 f"class of the model annotated ({list(classes)})")
        frames = pooled(parts)
        per_part = [Negatives.empty() if args.no_static_negatives else static_negatives(raw, d)
                    for d in args.data]
        negatives = sum(per_part, Negatives.empty())
        weights = source_weights(parts, per_part) if args.balance_sources else None
        coeffs = fit_calibration(frames, classes, args.radius, negatives, weights=weights)
        partial = CalibrationConfig(coefficients=coeffs)
        cal_frames = apply_calibration(frames, classes, partial)
        ops = thresholds_with_negatives(frames, negatives, classes, partial, args.radius)
        cal = CalibrationConfig(coefficients=coeffs,
                                thresholds={c: o["threshold"] for c, o in ops.items()},
                                fitted_on=tuple(str(d) for d in args.data))
        out = detector.with_calibration(cal)
        save_checkpoint(args.out, out.model, out.config)
        before, after = reliability(frames, args.radius), reliability(cal_frames, args.radius)
        report = {"model": str(args.model), "data": [str(d) for d in args.data],
                  "radius": args.radius, "balance_sources": args.balance_sources,
                  "coefficients": coeffs, "operating": ops,
                  "static_false_positives": {c: negatives.cls.count(c) for c in classes},
                  "reliability_before": before, "reliability_after": after}
        side = args.out.with_suffix(".calibration.json")
        side.write_text(json.dumps(report, indent=1))
        plot_reliability(args.out.with_suffix(".reliability.png"),
                         {"uncalibrated": before, "calibrated": after})
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"drow-eval calibrate: error: {exc}", file=sys.stderr)
        return 2
    print(f"drow-eval calibrate: ECE on the tuning data {before['ece']:.3f} -> "
          f"{after['ece']:.3f}; operating thresholds " +
          ", ".join(f"{c} {o['threshold']:.3f} (P {o['precision']:.2f}, R {o['recall']:.2f})"
                    for c, o in ops.items()) + f"; wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

