"""Recall at a model's operating thresholds against another model's best recall at that precision.

For each data path (a DROW split, an MCAP log; regions honoured) and class: the precision and recall
of `--model`'s detections at or above its `calibration.thresholds` (each detection for its own
class), and the largest recall `--baseline` reaches at a precision at least as high, read off its
own PR curve. This is the issue-11 check "recall at the operating thresholds stays within 0.02 of
the previous model's at the same precision", which squeezing the scores cannot pass.

    python benchmarks/operating_point.py --model NEW.pt --baseline OLD.pt --data PATH [PATH ...]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from drow_detect.detector import Detector  # noqa: E402
from evaluation.calibrate import at_thresholds, consumer_view  # noqa: E402
from evaluation.cli import detector_frames  # noqa: E402
from evaluation.config import load_evaluation_config  # noqa: E402
from evaluation.pr import match_frames  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", type=Path, default=None, help="default: the shipped model")
    p.add_argument("--baseline", type=Path, required=True)
    p.add_argument("--data", type=Path, nargs="+", required=True)
    p.add_argument("--radius", type=float, default=0.5)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    new, old = Detector.load(args.model), Detector.load(args.baseline)
    cfg = load_evaluation_config()
    rows = []
    for data in args.data:
        ops = at_thresholds(detector_frames(new, data, cfg), dict(new.config.calibration.thresholds),
                            args.radius)
        old_m = match_frames(consumer_view(detector_frames(old, data, cfg)), (args.radius,), "argmax")
        for c, op in ops.items():
            if not op["n_gt"] or op["precision"] is None:
                continue
            curve = old_m[c].curve(args.radius)
            ok = curve.precision >= op["precision"] - 1e-12
            r_old = float(curve.recall[ok].max()) if ok.any() else 0.0
            rows.append({"data": str(data), "class": c, "threshold": op["threshold"],
                         "precision": op["precision"], "recall": op["recall"],
                         "baseline_recall_at_precision": r_old,
                         "difference": op["recall"] - r_old})
    if args.json:
        print(json.dumps(rows))
        return 0
    print(f"{'data':<48}{'class':<12}{'thr':>6}{'P':>7}{'R':>7}{'R base':>8}{'diff':>8}")
    for r in rows:
        print(f"{Path(r['data']).name:<48}{r['class']:<12}{r['threshold']:>6.3f}{r['precision']:>7.3f}"
              f"{r['recall']:>7.3f}{r['baseline_recall_at_precision']:>8.3f}{r['difference']:>+8.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
