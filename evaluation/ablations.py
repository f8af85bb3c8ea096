"""The paper's ablation study as one command (`drow-eval ablations`).

Each variant changes one thing of the detector (no centring, no clamping, no resampling, raw
window, an MLP in place of the CNN) and is trained with the same budget, seed and data as the
paper's preprocessing; each gets the same voting-tuning budget on the validation split; all are
evaluated on the same test split and drawn in one figure.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from drow_detect.outputs import check_output_folder  # noqa: E402
from drow_detect.checkpoint import save_checkpoint  # noqa: E402
from drow_detect.config import DetectorConfig, load_detector_config  # noqa: E402
from drow_detect.detector import Detector  # noqa: E402
from drow_detect.train_config import TrainConfig, load_train_config  # noqa: E402
from drow_detect.training import train  # noqa: E402
from evaluation.config import EvaluationConfig, load_evaluation_config  # noqa: E402
from evaluation.cli import detector_frames  # noqa: E402
from evaluation.plots import COLOURS  # noqa: E402
from evaluation.pr import AGNOSTIC, summary  # noqa: E402
from evaluation.report import evaluate  # noqa: E402
from evaluation.tune import cache_outputs, tune_voting  # noqa: E402

VARIANTS: dict[str, dict] = {
    "paper": {},
    "no centring": {"cutout": {"centre": False}},
    "no clamping": {"cutout": {"clamp": False}},
    "no resampling": {"cutout": {"fixed_angular_window": True}},
    "raw window": {"cutout": {"raw": True}},
    "MLP": {"network": {"architecture": "mlp"}},
}
"""Variant name -> changes to the detector config (nested sections)."""


def variant_config(base: DetectorConfig, changes: dict) -> DetectorConfig:
    """`base` with the nested `changes` applied (validated like a config file)."""
    data = base.model_dump(mode="json")
    for section, values in changes.items():
        data[section] = {**data[section], **values}
    return DetectorConfig.model_validate_json(json.dumps(data), strict=True)


def run_variant(name: str, det_cfg: DetectorConfig, train_cfg: TrainConfig, val: str,
                test: str, out_dir: Path, eval_cfg: EvaluationConfig, tune_trials: int,
                progress: bool) -> dict:
    """Train, tune and evaluate one variant; returns its metrics at every radius."""
    t0 = time.perf_counter()
    history = train(train_cfg, out_dir, progress=progress, detector_config=det_cfg)
    detector = Detector.load(out_dir / "best.pt")
    if tune_trials > 0:
        voting, _ = tune_voting(detector, cache_outputs(detector, val, progress=progress),
                                tune_trials, train_cfg.seed, eval_cfg.headline_radius,
                                per_class=eval_cfg.per_class)
        config = detector.config.model_copy(update={"voting": voting})
        save_checkpoint(out_dir / "tuned.pt", detector.model, config)
        detector = Detector.load(out_dir / "tuned.pt")
    result = evaluate(detector_frames(detector, Path(test), eval_cfg, progress=progress),
                      eval_cfg)
    return {"name": name, "result": result, "seconds": time.perf_counter() - t0,
            "epochs": len(history), "val_loss": history[-1]["val"]["loss"],
            "metrics": {f"{r:g}": {n: summary(result.curves[n][r]) for n in result.names}
                        for r in result.radii}}


def plot_ablations(runs: Sequence[dict], path: Path, radius: float) -> Path:
    """One panel per class and the agnostic one; one PR curve per variant."""
    names = [*runs[0]["result"].classes, AGNOSTIC]
    fig, axes = plt.subplots(1, len(names), figsize=(4.2 * len(names), 4.6), squeeze=False)
    colours = plt.cm.tab10.colors
    for ax, name in zip(axes[0], names):
        for i, run in enumerate(runs):
            c = run["result"].curves[name][radius]
            if c.n_gt and len(c):
                ap = run["metrics"][f"{radius:g}"][name]["ap"]
                ax.plot([0.0, *c.recall], [c.precision[0], *c.precision], color=colours[i % 10],
                        lw=1.5, label=f"{run['name']} (AP {ap:.2f})")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.02)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_title(name, color=COLOURS.get(name, "k"))
        ax.set_xlabel("recall")
        ax.set_ylabel("precision")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="lower left")
        else:
            ax.text(0.5, 0.5, "no ground truth", ha="center", va="center",
                    transform=ax.transAxes, color="grey")
    fig.suptitle(f"ablations: precision/recall at {radius:g} m")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def report_markdown(runs: Sequence[dict], budget: str, radius: float, data: dict) -> str:
    names = [*runs[0]["result"].classes, AGNOSTIC]
    head = "| variant | " + " | ".join(f"AP {n}" for n in names) + " | peak-F1 agnostic | " \
           "EER agnostic | val loss | time (s) |"
    lines = ["# DROW ablation study", "", f"Budget (the same for every variant): {budget}.", "",
             f"Data: train `{data['train']}`, validation `{data['val']}`, test `{data['test']}`.",
             "", f"Numbers at {radius:g} m on the test split.", "", head,
             "|" + "---|" * (len(names) + 5)]

    def f(v: float | None) -> str:
        return "n/a" if v is None else f"{v:.3f}"

    for run in runs:
        m = run["metrics"][f"{radius:g}"]
        lines.append(f"| {run['name']} | " + " | ".join(f(m[n]["ap"]) for n in names)
                     + f" | {f(m[AGNOSTIC]['peak_f1'])} | {f(m[AGNOSTIC]['eer'])} | "
                     f"{run['val_loss']:.4f} | {run['seconds']:.0f} |")
    lines += ["", "![ablations](ablations.png)", ""]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """`drow-eval ablations --train DIR --val DIR --test DIR --out DIR [budget options]`."""
    p = argparse.ArgumentParser(prog="drow-eval ablations", description=__doc__)
    p.add_argument("--train", required=True, help="training split (DROW folder or MCAP)")
    p.add_argument("--val", required=True, help="validation split")
    p.add_argument("--test", required=True, help="test split")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--train-config", type=Path, help="base drow-train config "
                   "(default: config/train.yaml)")
    p.add_argument("--detector-config", type=Path, help="base detector config "
                   "(default: config/detector.yaml)")
    p.add_argument("--config", type=Path, help="evaluation config (default: config/evaluation.yaml)")
    p.add_argument("--epochs", type=int, default=4, help="epochs per variant (default 4)")
    p.add_argument("--batches-per-epoch", type=int, default=100)
    p.add_argument("--tune-trials", type=int, default=20,
                   help="voting-tuning trials per variant on --val (0: untuned)")
    p.add_argument("--variants", nargs="+", choices=sorted(VARIANTS), default=list(VARIANTS))
    p.add_argument("-q", "--quiet", action="store_true")
    args = p.parse_args(list(argv) if argv is not None else None)
    try:
        check_output_folder(args.out, [args.train, args.val, args.test, args.config,
                                       args.detector_config, args.train_config])
        eval_cfg = load_evaluation_config(args.config)
        base_det = load_detector_config(args.detector_config)
        base_train = load_train_config(args.train_config).model_copy(update={
            "train_data": (args.train,), "val_data": (args.val,), "epochs": args.epochs,
            "batches_per_epoch": args.batches_per_epoch})
        budget = (f"{args.epochs} epochs x {base_train.batches_per_epoch} batches of "
                  f"{base_train.batch_size} windows ({base_train.optimiser.name}, seed "
                  f"{base_train.seed}), {args.tune_trials} voting-tuning trials")
        args.out.mkdir(parents=True, exist_ok=True)
        runs = []
        for name in args.variants:
            if not args.quiet:
                print(f"drow-eval ablations: {name}", flush=True)
            runs.append(run_variant(name, variant_config(base_det, VARIANTS[name]), base_train,
                                    args.val, args.test, args.out / name.replace(" ", "_"),
                                    eval_cfg, args.tune_trials, not args.quiet))
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"drow-eval ablations: error: {exc}", file=sys.stderr)
        return 2
    radius = eval_cfg.headline_radius
    plot_ablations(runs, args.out / "ablations.png", radius)
    data = {"train": args.train, "val": args.val, "test": args.test}
    (args.out / "report.md").write_text(report_markdown(runs, budget, radius, data))
    (args.out / "ablations.json").write_text(json.dumps(
        {"budget": budget, "data": data, "variants": [
            {k: v for k, v in r.items() if k != "result"} for r in runs]}, indent=1))
    if not args.quiet:
        print(f"drow-eval ablations: {len(runs)} variants; wrote {args.out / 'report.md'}")
    return 0
