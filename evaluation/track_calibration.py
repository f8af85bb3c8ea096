"""`drow-eval calibrate-tracks`: fit the tracker's confidence calibration on tuning data.

    drow-eval calibrate-tracks --data LOG|FOLDER [...] --out DIR
                               [--fusion-config YAML [...]] [--model CKPT] [--config EVAL_YAML]

Each log runs through the perception pipeline as `drow-eval compare` runs it (the MHT only),
with the tracker's calibration off, so that a track's confidence is sigmoid(E) of its existence
evidence E. Every published track at every scored scan is one sample: its features
(`drow_track.scoring.published_features`: E, whether it took a detection within the last scan
period, that detection's score log-odds) and whether it matches a labelled object of any class
within the headline radius (the log's evaluation region and don't-care objects honoured as in
`compare`).
A logistic map with non-negative slopes (`drow_detect.calibration.fit_logistic`) is fitted
by maximum likelihood, each --data source weighing the same (a small real tuning file counts
as much as a large simulated split; `--pooled` weighs every track the same).

DIR gets `confidence.yaml` (the tracker YAML's `confidence:` section to paste), `metrics.json`
(coefficients; per source the tracks, their share matching an object, ECE and agnostic AP of
the tracks with and without the calibration), `report.md` and `reliability.png`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import yaml

from drow_detect.outputs import check_output_folder, report_errors
from evaluation.calibrate import agnostic_outcomes, plot_reliability, reliability, rescored
from evaluation.frames import EvalFrames, pooled
from evaluation.pr import AGNOSTIC, average_precision
from evaluation.report import evaluate

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class TrackSamples:
    """One source's published tracks at its scored scans: features (n, 3), 0/1 labels (n,),
    the scored frames (tracks as detections, uncalibrated confidence) and the source's name."""

    name: str
    x: np.ndarray
    y: np.ndarray
    frames: EvalFrames


def track_samples(name: str, runs: Sequence, radius: float, tracker_cfg,
                  whole_scan: bool = False) -> TrackSamples:
    """Samples of the `tracked` side of `runs` (`evaluation.compare.LogRun` of a tracker with
    the calibration off, `tracker_cfg`) at `radius`, in the frames' order. Labels come from the
    protocol's matching with the tracks ranked by their uncalibrated confidence."""
    from drow_detect.data.ground_truth import CLASSES
    from drow_track.scoring import published_features
    from evaluation.cli import build_frames
    from evaluation.frames import annotated_classes

    classes = annotated_classes([f for r in runs for f in r.frames], CLASSES)
    xs, parts = [], []
    for r in runs:
        if len(r.published) != len(r.frames):
            raise ValueError(f"{r.path}: {len(r.published)} published steps for "
                             f"{len(r.frames)} scored frames")
        frames, dets = r.view("tracked", radius)
        ef = build_frames(r.path, frames, dets, classes, whole_scan)
        if ef.det_tag is None:
            raise ValueError(f"{r.path}: tracked detections carry no track index")
        steps = [r.published[f] for f in ef.det_frame.tolist()]
        tracks = [published[int(t)] for (_, published), t in zip(steps, ef.det_tag)]
        stamps = np.array([stamp for stamp, _ in steps], dtype=np.float64)
        xs.append(published_features(tracks, stamps, tracker_cfg))
        parts.append(ef)
    frames = pooled(parts)
    x = np.concatenate(xs) if xs else np.zeros((0, 3))
    return TrackSamples(name, x, agnostic_outcomes(frames, radius).astype(np.float64), frames)


def fit_track_calibration(samples: Sequence[TrackSamples], balance: bool = True
                          ) -> tuple[float, float, float, float]:
    """(a, b, c, d) of `drow_track.config.ConfidenceConfig` by maximum likelihood over all
    samples; with `balance` each source's samples weigh 1 / (its count) in total."""
    from drow_detect.calibration import fit_logistic

    x = np.concatenate([s.x for s in samples])
    y = np.concatenate([s.y for s in samples])
    names = ", ".join(s.name for s in samples)
    if not len(y):
        raise ValueError(f"{names}: no published track at any scored scan: nothing to fit")
    if y.min() == y.max():
        raise ValueError(f"{names}: every one of the {len(y)} tracks is "
                         f"{'right' if y[0] else 'wrong'}: a calibration needs both")
    w = (np.concatenate([np.full(len(s.y), 1.0 / len(s.y)) for s in samples if len(s.y)])
         if balance else None)
    a, b, c, d = fit_logistic(x, y, weight=w)
    return a, b, c, d


def source_metrics(s: TrackSamples, coef: Sequence[float], radius: float, cfg) -> dict:
    """Tracks, share right, ECE and agnostic AP before and after the calibration."""
    from drow_track.scoring import mapped_confidence

    after = rescored(s.frames, mapped_confidence(s.x, coef))
    out: dict = {"source": s.name, "tracks": int(len(s.y)),
                 "right_share": float(s.y.mean()) if len(s.y) else None}
    for key, fr in (("uncalibrated", s.frames), ("calibrated", after)):
        curve = evaluate(fr, cfg).curves[AGNOSTIC][radius]
        out[key] = {"ap": average_precision(curve),
                    "reliability": reliability(fr, radius, agnostic=True)}
    return out


def report_markdown(m: dict) -> str:
    """report.md: the coefficients and, per source, what the calibration does."""
    a, b, c, d = m["calibration"]
    lines = ["# Track confidence calibration", "",
             f"confidence = sigmoid({a:.4f} E + {b:.4f} h + {c:.4f} h logit(s) + {d:.4f}), "
             "E the existence evidence, h 1 when seen within the last scan period, s the score of "
             f"its last detection; fitted on {len(m['sources'])} source(s), "
             f"{'each weighing the same' if m['balanced'] else 'every track the same'}; right = "
             f"matches a labelled object of any class within {m['radius']:g} m.", "",
             "| source | tracks | right | ECE before | ECE after | AP before | AP after |",
             "|---|---|---|---|---|---|---|"]
    fmt = lambda v: "-" if v is None else f"{v:.3f}"  # noqa: E731
    for s in m["sources"]:
        u, k = s["uncalibrated"], s["calibrated"]
        lines.append(f"| {s['source']} | {s['tracks']} | {fmt(s['right_share'])} | "
                     f"{u['reliability']['ece']:.3f} | {k['reliability']['ece']:.3f} | "
                     f"{fmt(u['ap'])} | {fmt(k['ap'])} |")
    lines += ["", "Paste into the tracker YAML (`config/tracker.yaml`):", "", "```yaml",
              m["yaml"].rstrip(), "```"]
    if m.get("plot"):
        lines += ["", f"![reliability]({m['plot']})"]
    return "\n".join(lines) + "\n"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="drow-eval calibrate-tracks", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, nargs="+", required=True,
                   help="tuning sources: MCAP logs with ground truth, or folders of them")
    p.add_argument("--fusion-config", type=Path, nargs="+", default=None,
                   help="pipeline YAML: one for every source, or one per --data in order "
                        "(default: the package's config/fusion.yaml)")
    p.add_argument("--model", type=Path, default=None, help="checkpoint (default: the config's)")
    p.add_argument("--config", type=Path, default=None, help="evaluation YAML")
    p.add_argument("--out", type=Path, required=True, help="folder to write")
    p.add_argument("--pooled", action="store_true",
                   help="weigh every track the same instead of every source")
    p.add_argument("--whole-scan", action="store_true", help="ignore the logs' regions")
    p.add_argument("-q", "--quiet", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from drow_detect.detector import Detector  # lazily: loads torch
    from drow_track.config import TrackerConfig, default_config_path, load_config
    from evaluation.compare import _logs, run_log
    from evaluation.config import load_evaluation_config
    from fusion.config import load_fusion_config

    fusion = args.fusion_config or [None]
    if len(fusion) not in (1, len(args.data)):
        raise ValueError(f"--fusion-config: give one, or one per --data ({len(args.data)}), "
                         f"not {len(fusion)}")
    fusion = fusion * len(args.data) if len(fusion) == 1 else fusion
    check_output_folder(args.out, [*args.data, args.model, args.config,
                                   *[f for f in fusion if f is not None]])
    cfg = load_evaluation_config(args.config)
    radius = cfg.headline_radius
    fusion_cfgs = [load_fusion_config(f) for f in fusion]
    paths = {f.tracker_config or (default_config_path() if default_config_path().is_file()
                                  else None) for f in fusion_cfgs}
    if len(paths) > 1:
        raise ValueError(f"the fusion configs name different tracker configs "
                         f"({sorted(str(p) for p in paths)}): calibrate one tracker at a time")
    tpath = paths.pop()
    tracker_cfg = (load_config(tpath) if tpath else TrackerConfig()).uncalibrated()
    detectors: dict = {}
    samples = []
    for data, fcfg in zip(args.data, fusion_cfgs):
        model = args.model or fcfg.model
        key = (str(model), fcfg.precision)
        if key not in detectors:
            detectors[key] = Detector.load(model, precision=fcfg.precision)
        runs = [run_log(p, fcfg, detectors[key], tracker_cfg, cfg.stamp_tolerance_s,
                        progress=not args.quiet, whole_scan=args.whole_scan, gnn=False)
                for p in _logs(data, "calibrate-tracks")]
        samples.append(track_samples(str(data), runs, radius, tracker_cfg, args.whole_scan))
    coef = fit_track_calibration(samples, balance=not args.pooled)
    snippet = yaml.safe_dump({"confidence": {"calibration": [round(v, 6) for v in coef]}},
                             default_flow_style=None, sort_keys=False)
    m: dict = {"calibration": list(coef), "radius": radius, "balanced": not args.pooled,
               "tracker_config": str(tpath) if tpath else None,
               "sources": [source_metrics(s, coef, radius, cfg) for s in samples],
               "yaml": snippet}
    args.out.mkdir(parents=True, exist_ok=True)
    m["plot"] = plot_reliability(args.out / "reliability.png", {
        f"{Path(s['source']).name} {key}": s[key]["reliability"]
        for s in m["sources"] for key in ("uncalibrated", "calibrated")},
        ylabel="share of tracks matching an object (any class)").name
    (args.out / "confidence.yaml").write_text(
        f"# drow-eval calibrate-tracks on {', '.join(str(d) for d in args.data)}\n" + snippet)
    (args.out / "metrics.json").write_text(json.dumps(m, indent=1, allow_nan=False) + "\n")
    (args.out / "report.md").write_text(report_markdown(m))
    if not args.quiet:
        print(f"drow-eval calibrate-tracks: confidence.calibration "
              f"{[round(v, 4) for v in coef]}; ECE " + ", ".join(
                  f"{Path(s['source']).name} {s['uncalibrated']['reliability']['ece']:.3f} -> "
                  f"{s['calibrated']['reliability']['ece']:.3f}" for s in m["sources"])
              + f"; wrote {args.out}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s")
    return report_errors("drow-eval calibrate-tracks", lambda: run(args), args.out)


if __name__ == "__main__":
    sys.exit(main())
