"""Recall by visibility on simulated data (`drow-eval visibility`): what does the detector miss?

DROW files do not say how many beams hit each object; the simulator knows (`SimFrame.returns`).
This re-simulates a split - seed and split fix every recording, so these are the scans `drow-sim`
wrote - runs the detector on its annotated scans, and counts per class and per bin of returns
the share of objects that a detection at or above a score threshold finds within R: with the
right class (one optimal matching per class, as drow-eval's per-class curves) and with any class
(one class-agnostic matching, as its agnostic curves). These are separate matchings, so in a
crowd a bin's right-class recall can exceed its any-class recall. Objects with fewer returns than
the ground truth's `min_returns` are counted too, in bins of their own (`min_returns` is always a
bin edge): they are not labelled, so a detection on one is a false positive in `drow-eval`.
Re-simulate with the protocol the split was made with (`--batch-every`, `--annotate-all`).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from drow_detect.outputs import check_output_folder
from drow_detect.data.ground_truth import GtObject
from drow_detect.detection import Detection
from drow_detect.detector import Detector
from evaluation.matching import assign
from evaluation.sim.config import SimConfig, load_sim_config, with_protocol
from evaluation.sim.simulator import recordings

DEFAULT_EDGES: tuple[int, ...] = (1, 5, 8, 16, 32)
"""Lower edges of the returns bins: 1-4, 5-7, 8-15, 16-31, 32 and more."""


@dataclass
class VisibilityCounts:
    """Per class and returns bin: objects, found with the right class, found with any class."""

    classes: tuple[str, ...]
    edges: tuple[int, ...] = DEFAULT_EDGES
    n: np.ndarray = field(init=False)
    found_class: np.ndarray = field(init=False)
    found_any: np.ndarray = field(init=False)
    frames: int = 0

    def __post_init__(self) -> None:
        if list(self.edges) != sorted(set(self.edges)) or self.edges[0] < 1:
            raise ValueError(f"bin edges must be increasing and >= 1, got {list(self.edges)}")
        shape = (len(self.classes), len(self.edges))
        self.n = np.zeros(shape, np.int64)
        self.found_class = np.zeros(shape, np.int64)
        self.found_any = np.zeros(shape, np.int64)

    def bin_of(self, returns: int) -> int:
        return int(np.searchsorted(self.edges, returns, side="right")) - 1

    def labels(self) -> list[str]:
        e = self.edges
        return [f"{lo}-{e[i + 1] - 1}" if i + 1 < len(e) else f">={lo}" for i, lo in enumerate(e)]

    def add_frame(self, objects: Sequence[GtObject], returns: dict[int, int],
                  detections: Sequence[Detection], radius: float, threshold: float) -> None:
        """Count one scan: `objects` with >= 1 return, matched optimally within `radius`."""
        self.frames += 1
        objs = [o for o in objects if returns.get(o.id, 0) >= self.edges[0] and o.cls in self.classes]
        if not objs:
            return
        dets = [d for d in detections if d.score >= threshold]
        row = np.array([self.classes.index(o.cls) for o in objs])
        col = np.array([self.bin_of(returns[o.id]) for o in objs])
        np.add.at(self.n, (row, col), 1)
        gt_xy = np.array([[o.x, o.y] for o in objs])
        det_xy = np.array([[d.x, d.y] for d in dets]).reshape(-1, 2)
        order = np.argsort([-d.score for d in dets], kind="stable")
        _, g = assign(det_xy, gt_xy, radius, order)
        np.add.at(self.found_any, (row[g], col[g]), 1)
        for k, c in enumerate(self.classes):
            gi = np.flatnonzero(row == k)
            di = np.array([i for i, d in enumerate(dets) if d.cls == c], dtype=np.intp)
            if gi.size == 0 or di.size == 0:
                continue
            sub_order = np.argsort([-dets[i].score for i in di], kind="stable")
            _, g = assign(det_xy[di], gt_xy[gi], radius, sub_order)
            np.add.at(self.found_class, (row[gi[g]], col[gi[g]]), 1)

    def to_json(self) -> dict:
        def rate(a: np.ndarray, i: int, j: int) -> float | None:
            return float(a[i, j] / self.n[i, j]) if self.n[i, j] else None

        return {"frames": self.frames, "bins": self.labels(),
                "classes": {c: [{"bin": b, "objects": int(self.n[i, j]),
                                 "recall_class": rate(self.found_class, i, j),
                                 "recall_any_class": rate(self.found_any, i, j)}
                                for j, b in enumerate(self.labels())]
                            for i, c in enumerate(self.classes)}}


def count_split(detector: Detector, sim: SimConfig, split: str, seed: int, n_scans: int,
                radius: float = 0.5, threshold: float = 0.0, edges: tuple[int, ...] = DEFAULT_EDGES,
                batch: int = 32, progress: bool = True) -> VisibilityCounts:
    """Simulate (split, seed, n_scans) and count recall by returns on its annotated scans."""
    m = sim.ground_truth.min_returns
    counts = VisibilityCounts(tuple(detector.classes), tuple(sorted(set(edges) | ({m} if m >= 1 else set()))))
    pad = detector.config.cutout.padding_depth

    def annotated() -> Iterator[tuple[Any, Any, Any]]:
        """(scan, inputs, frame) of the annotated frames; every frame feeds the history."""
        with tqdm(total=n_scans, unit="scan", disable=not progress, desc="visibility") as bar:
            for rec, n in recordings(sim, split, seed, n_scans):
                history = detector.history()  # temporal models: the recording's odometry
                for f in rec.frames(n):
                    bar.update(1)
                    ch = (history.step(f.scan, f.odom, pad, inputs=f.annotated, base=True)
                          if detector.temporal else None)
                    if f.annotated:
                        yield f.scan, ch, f

    for _, f, ds in detector.stream(annotated(), batch):
        # the labelled objects, and those unlabelled only for want of returns (hit by a beam,
        # within range); the labelled bins then hold exactly drow-eval's ground truth
        listed = {o.id for o in f.gt.objects}
        objs = [o for o in f.truth.objects if o.id in listed
                or (f.returns.get(o.id, 0) < m and np.hypot(o.x, o.y) <= sim.ground_truth.max_range)]
        counts.add_frame(objs, f.returns, ds, radius, threshold)
    return counts


def report_markdown(counts: VisibilityCounts, header: str) -> str:
    lines = [header, "", "| class | returns | objects | recall (right class) | recall (any class) |",
             "|---|---|---|---|---|"]
    for c, rows in counts.to_json()["classes"].items():
        for r in rows:
            fmt = [("–" if v is None else f"{v:.2f}") for v in (r["recall_class"], r["recall_any_class"])]
            lines.append(f"| {c} | {r['bin']} | {r['objects']} | {fmt[0]} | {fmt[1]} |")
    return "\n".join(lines) + "\n"


def plot(counts: VisibilityCounts, path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.arange(len(counts.edges))
    w = 0.8 / len(counts.classes)
    for i, c in enumerate(counts.classes):
        with np.errstate(invalid="ignore", divide="ignore"):
            rc = np.where(counts.n[i] > 0, counts.found_class[i] / counts.n[i], np.nan)
            ra = np.where(counts.n[i] > 0, counts.found_any[i] / counts.n[i], np.nan)
        xs = x + (i - (len(counts.classes) - 1) / 2) * w
        ax.bar(xs, rc, w, label=f"{c}: right class")
        ax.scatter(xs, ra, marker="_", s=300, color="black", zorder=3,
                   label="any class" if i == 0 else None)
    ax.set_xticks(x, counts.labels())
    ax.set_xlabel("returns on the object")
    ax.set_ylabel("recall")
    ax.set_ylim(0, 1)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: Sequence[str] | None = None) -> int:
    """`drow-eval visibility --split S --seed N --scans M --out DIR [--model CKPT] [...]`."""
    p = argparse.ArgumentParser(prog="drow-eval visibility", description=__doc__.split("\n")[0])
    p.add_argument("--model", type=Path, default=None, help="checkpoint (default: the shipped model)")
    p.add_argument("--split", required=True, choices=("train", "val", "test"))
    p.add_argument("--seed", required=True, type=int, help="the seed drow-sim was given")
    p.add_argument("--scans", required=True, type=int, help="the --scans drow-sim was given")
    p.add_argument("--sim-config", type=Path, default=None, help="simulator YAML (default: config/sim.yaml)")
    p.add_argument("--annotate-all", action="store_true", help="as drow-sim --annotate-all")
    p.add_argument("--batch-every", type=int, default=None, metavar="K", help="as drow-sim --batch-every")
    p.add_argument("--out", required=True, type=Path, help="folder for visibility.{json,md,png}")
    p.add_argument("--radius", type=float, default=0.5, help="matching radius (m)")
    p.add_argument("--threshold", type=float, default=0.0,
                   help="score threshold (default 0: every detection; drow-eval's peak-F1 threshold "
                        "is in its metrics.json)")
    p.add_argument("-q", "--quiet", action="store_true")
    args = p.parse_args(list(argv) if argv is not None else None)
    if args.scans < 1 or args.seed < 0 or args.radius <= 0:
        print("drow-eval visibility: --scans >= 1, --seed >= 0 and --radius > 0 are needed",
              file=sys.stderr)
        return 2
    try:
        check_output_folder(args.out, [args.model, args.sim_config])
        sim = with_protocol(load_sim_config(args.sim_config), args.annotate_all, args.batch_every)
        detector = Detector.load(args.model)
        counts = count_split(detector, sim, args.split, args.seed, args.scans, args.radius,
                             args.threshold, progress=not args.quiet)
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"drow-eval visibility: error: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    what = (f"{args.split} split (seed {args.seed}, {args.scans} scans), {counts.frames} annotated "
            f"scans; detections with score >= {args.threshold:g} within {args.radius:g} m; labelled "
            f"objects have >= {sim.ground_truth.min_returns} returns")
    (args.out / "visibility.json").write_text(json.dumps(
        {"model": str(args.model or "shipped"), "what": what, **counts.to_json()}, indent=1))
    table = report_markdown(counts, f"Recall by returns: {what}.")
    (args.out / "visibility.md").write_text(table)
    plot(counts, args.out / "visibility.png", f"recall by returns: {args.split}, T >= {args.threshold:g}")
    if not args.quiet:
        print(table)
    return 0
