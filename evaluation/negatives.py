"""False positives on a recording without objects (`drow-eval negatives`).

A log of a scene with no wheelchairs, walkers or persons (`../shared/realdata/leigh_empty_room.mcap`)
is the plain real-world false-positive check: every detection there is wrong. This counts, per
laser topic, the detections per scan of each class (counted by `class`, the most probable class,
what a consumer reads) at a score threshold (default 0.5: with calibrated scores, "more likely
real than not") and at the model's operating thresholds (`calibration.thresholds`), and draws
where they were on top of the scans.

    drow-eval negatives --data LOG.mcap --out DIR [--model CKPT] [--topics T ...] [--threshold S]
                        [--fusion-config config/fusion_X.yaml]

With `--fusion-config`, each laser's returns of the robot's own body (its `mask_deg`, the
config's `footprint`) are read as no return first, as `drow-run` and `drow-node` do with that
config; the counts then say what the pipeline's detector sees. Without it: the raw scans.
`negatives_worst.png` shows the highest-scoring false positives one by one, each with the scan
points around it (what the detector took for an object).
"""

from __future__ import annotations

import argparse
import heapq
import json
import logging
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from drow_detect.outputs import check_output_folder, report_errors
from drow_detect.data.mcap_io import McapLog
from drow_detect.detection import Detection
from drow_detect.detector import Detector
from drow_detect.poses import Pose
from fusion.config import load_fusion_config
from fusion.replay import plan_log
from fusion.self_mask import SelfMask

log = logging.getLogger(__name__)

CROP_M = 1.2
"""Half-width of the square of scan points kept around each of the worst false positives."""


@dataclass(order=True)
class FalsePositive:
    """One detection on a scene without objects, with the scan points around it (laser frame)."""

    score: float
    topic: str = field(compare=False)
    scan_index: int = field(compare=False)
    x: float = field(compare=False)
    y: float = field(compare=False)
    cls: str = field(compare=False)
    points: np.ndarray = field(compare=False, repr=False)


def keep_worst(worst: list[FalsePositive], candidate: FalsePositive, k: int) -> None:
    """Keep the `k` highest-scoring false positives in the min-heap `worst`."""
    if len(worst) < k:
        heapq.heappush(worst, candidate)
    elif k and candidate.score > worst[0].score:
        heapq.heapreplace(worst, candidate)


def count_detections(detector: Detector, log_path: Path, topic: str, threshold: float,
                     batch: int = 32, progress: bool = False, self_mask: SelfMask | None = None,
                     mount: Pose | None = None, worst: list[FalsePositive] | None = None,
                     keep: int = 24
                     ) -> tuple[dict, np.ndarray, list[tuple[float, float, str]]]:
    """(counts, points of the last scan, detections >= threshold as (x, y, class)) of one topic.

    counts: scans, and per class detections per scan at `threshold` and at the operating
    thresholds, plus the score distribution's upper quantiles, and the returns `self_mask`
    (the robot's own body; `mount`: this laser's, for a footprint) read as no return. `worst`:
    a heap that keeps the `keep` highest-scoring detections of every topic passed it.
    """
    if detector.temporal:
        raise ValueError("negatives counts single-scan models (a temporal model needs odometry)")
    mlog = McapLog(log_path)
    n_scans = 0
    at_t = {c: 0 for c in detector.classes}
    at_op = {c: 0 for c in detector.classes}
    scores: list[float] = []
    where: list[tuple[float, float, str]] = []
    last_points = np.zeros((0, 2))
    pending = []

    def flush() -> None:
        nonlocal n_scans
        for scan, dets in zip(pending, detector.detect_batch(pending)):
            if worst is not None:
                for d in dets:
                    if len(worst) < keep or d.score > worst[0].score:
                        keep_worst(worst, FalsePositive(d.score, topic, n_scans, d.x, d.y, d.cls,
                                                        _crop(scan, d.x, d.y)), keep)
            n_scans += 1
            _tally(dets, threshold, at_t, where)
            for d in detector.published(dets):
                at_op[d.cls] += 1
            scores.extend(d.score for d in dets)
        pending.clear()

    topic = mlog.resolve_scan_topic(topic)  # a wrong name: the error lists the file's topics
    total = mlog.topics()[topic].count
    masked = 0
    for scan in tqdm(mlog.scans(topic), total=total, desc=topic, unit="scan",
                     disable=not progress, leave=False):
        if self_mask:
            scan, n = self_mask.apply(topic, scan, mount)
            masked += n
        pending.append(scan)
        last_points = scan.points()
        if len(pending) >= batch:
            flush()
    if pending:
        flush()
    if n_scans == 0:
        raise ValueError(f"{log_path}: topic {topic} has no scans")
    q = np.quantile(scores, [0.5, 0.9, 0.99]).tolist() if scores else [None] * 3
    counts = {"scans": n_scans,
              "per_scan_at_threshold": {c: at_t[c] / n_scans for c in detector.classes},
              "per_scan_at_operating": {c: at_op[c] / n_scans for c in detector.classes},
              "operating_thresholds": dict(detector.config.calibration.thresholds),
              "score_quantiles_50_90_99": q,
              "self_masked_returns": masked}
    return counts, last_points, where


def _crop(scan, x: float, y: float) -> np.ndarray:
    pts = scan.points()
    return pts[(np.abs(pts[:, 0] - x) <= CROP_M) & (np.abs(pts[:, 1] - y) <= CROP_M)]


def plot_worst(path: Path, worst: Sequence[FalsePositive], cols: int = 6) -> Path:
    """The worst false positives, highest score first: each with its scan points, a 0.35 m
    circle and an arrow towards the laser."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    items = sorted(worst, reverse=True)
    rows = max(1, -(-len(items) // cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3 * cols, 3 * rows), squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, fp in zip(axes.flat, items):
        ax.set_axis_on()
        ax.scatter(fp.points[:, 0], fp.points[:, 1], s=3, c="k")
        ax.add_patch(plt.Circle((fp.x, fp.y), 0.35, fill=False, color="r"))
        r = float(np.hypot(fp.x, fp.y))
        if r > 0:
            ax.arrow(fp.x, fp.y, -0.5 * fp.x / r, -0.5 * fp.y / r, color="b", head_width=0.05)
        ax.set_xlim(fp.x - CROP_M, fp.x + CROP_M)
        ax.set_ylim(fp.y - CROP_M, fp.y + CROP_M)
        ax.set_aspect("equal")
        ax.set_title(f"{fp.topic} #{fp.scan_index}: {fp.cls} {fp.score:.2f}, {r:.1f} m",
                     fontsize=7)
    fig.suptitle("Highest-scoring false positives (blue: towards the laser)")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def _tally(dets: Sequence[Detection], threshold: float, counts: dict[str, int],
           where: list[tuple[float, float, str]]) -> None:
    for d in dets:
        if d.score >= threshold:
            counts[d.cls] += 1
            where.append((d.x, d.y, d.cls))


def plot_negatives(path: Path, panels: list[tuple[str, np.ndarray, list]], threshold: float
                   ) -> Path:
    """One panel per topic: the last scan's points and every detection >= threshold."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drow_detect.data.ros_convert import CLASS_COLOURS

    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 5), squeeze=False)
    for ax, (topic, pts, where) in zip(axes[0], panels):
        ax.scatter(pts[:, 0], pts[:, 1], s=1, c="0.4", label="last scan")
        for cls, colour in CLASS_COLOURS.items():
            xy = np.array([(x, y) for x, y, c in where if c == cls]).reshape(-1, 2)
            if len(xy):
                ax.scatter(xy[:, 0], xy[:, 1], s=6, color=colour, alpha=0.3,
                           label=f"{cls} ({len(xy)})")
        ax.plot(0, 0, "k^")
        ax.set_title(f"{topic}: detections with score >= {threshold:g}")
        ax.set_aspect("equal")
        ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="drow-eval negatives", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, required=True, help="MCAP log of a scene without objects")
    p.add_argument("--out", type=Path, required=True, help="output folder (created)")
    p.add_argument("--model", type=Path, default=None, help="checkpoint (default: shipped model)")
    p.add_argument("--topics", nargs="+", default=None,
                   help="LaserScan topics (default: every LaserScan topic of the log)")
    p.add_argument("--threshold", type=float, default=0.5, help="score threshold (default 0.5)")
    p.add_argument("--fusion-config", type=Path, default=None, metavar="YAML",
                   help="read the robot's own body (this pipeline config's mask_deg and "
                        "footprint) as no return first, as drow-run does")
    p.add_argument("-q", "--quiet", action="store_true")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="%(name)s: %(message)s")
    return report_errors("drow-eval negatives", lambda: _run(args), args.out)


def _run(args: argparse.Namespace) -> int:
    check_output_folder(args.out, [args.data, args.model, args.fusion_config])
    detector = Detector.load(args.model)
    fusion = load_fusion_config(args.fusion_config) if args.fusion_config else None
    self_mask = SelfMask.from_config(fusion) if fusion else None
    mounts = plan_log(McapLog(args.data), fusion).mounts if fusion else {}  # config or /tf_static
    topics = args.topics or McapLog(args.data).scan_topics()
    result, panels, worst = {}, [], []
    for t in topics:
        counts, pts, where = count_detections(detector, args.data, t, args.threshold,
                                              progress=not args.quiet, self_mask=self_mask,
                                              mount=mounts.get(t), worst=worst)
        result[t] = counts
        panels.append((t, pts, where))
    args.out.mkdir(parents=True, exist_ok=True)
    summary = {"data": str(args.data), "model": str(args.model or "default model"),
               "threshold": args.threshold,
               "fusion_config": str(args.fusion_config) if args.fusion_config else None,
               "topics": result}
    (args.out / "negatives.json").write_text(json.dumps(summary, indent=1))
    plot_negatives(args.out / "negatives.png", panels, args.threshold)
    if worst:
        plot_worst(args.out / "negatives_worst.png", worst)
    for t, c in result.items():
        at_t = ", ".join(f"{k} {v:.3f}" for k, v in c["per_scan_at_threshold"].items())
        at_op = ", ".join(f"{k} {v:.3f}" for k, v in c["per_scan_at_operating"].items())
        print(f"{t}: {c['scans']} scans; per scan at >= {args.threshold:g}: {at_t}; "
              f"at operating thresholds: {at_op}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
