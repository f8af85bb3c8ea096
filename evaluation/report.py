"""Run the protocol on `EvalFrames` and write `metrics.json` and `report.md`.

`evaluate` is the library entry point (the CLI and studies call it); `metrics` turns its result
into the JSON of metrics.json: per ``radius_<R>`` per class (``agnostic`` first) the AP,
peak-F1, EER, n_gt, n_det and the operating point at peak-F1, then ``n_frames``, ``data``,
``model``, the evaluated ``classes``, the ``headline_radius``, the ``distance`` tables and the
evaluation ``region`` (null without one; else whether it was applied, its frame and vertex count,
and how many labels and detections lay outside it and were dropped, `RegionSummary.to_json`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from evaluation.config import EvaluationConfig
from evaluation.distance import DistanceCurve, bin_edges, distance_curve
from evaluation.frames import EvalFrames, RegionSummary
from evaluation.pr import AGNOSTIC, ModeMatches, PRCurve, match_frames, peak_f1, summary


@dataclass(frozen=True)
class EvaluationResult:
    """Curves per class (agnostic first) and radius, and the distance tables at the headline."""

    classes: tuple[str, ...]
    radii: tuple[float, ...]
    headline_radius: float
    n_frames: int
    matches: dict[str, ModeMatches]
    curves: dict[str, dict[float, PRCurve]]
    distance: dict[str, DistanceCurve]
    per_class: str = "all"
    region: RegionSummary | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return (AGNOSTIC, *self.classes)


def evaluate(frames: EvalFrames, cfg: EvaluationConfig = EvaluationConfig()) -> EvaluationResult:
    """All curves and numbers of the protocol for `frames`."""
    radii = tuple(sorted(cfg.radii))
    matches = match_frames(frames, radii, cfg.per_class)
    curves = {name: {r: mm.curve(r) for r in radii} for name, mm in matches.items()}
    edges = bin_edges(cfg.distance.bin_m, cfg.distance.max_m)
    dist = {}
    for name, mm in matches.items():
        t = cfg.distance.threshold
        if t is None:
            c = curves[name][cfg.headline_radius]
            _, k = peak_f1(c)
            if k is None:
                continue
            t = float(c.thresholds[k])
        dist[name] = distance_curve(frames, mm, cfg.headline_radius, t, edges)
    return EvaluationResult(frames.classes, radii, cfg.headline_radius, frames.n_frames,
                            matches, curves, dist, cfg.per_class, frames.region)


def radius_key(r: float) -> str:
    return f"radius_{r:g}"


def metrics(result: EvaluationResult, data: str, model: str) -> dict:
    """The content of metrics.json (plain JSON; undefined numbers are null)."""
    out: dict = {}
    for r in result.radii:
        out[radius_key(r)] = {name: summary(result.curves[name][r]) for name in result.names}
    out["n_frames"] = result.n_frames
    out["data"] = data
    out["model"] = model
    out["classes"] = list(result.classes)
    out["headline_radius"] = result.headline_radius
    out["per_class"] = result.per_class
    out["distance"] = {name: d.to_json() for name, d in result.distance.items()}
    out["region"] = None if result.region is None else result.region.to_json()
    return out


def write_metrics(path: str | Path, m: dict) -> Path:
    path = Path(path)
    path.write_text(json.dumps(m, indent=2, allow_nan=False) + "\n")
    return path


def _f(v: float | None, digits: int = 3) -> str:
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


PER_CLASS_TEXT = {
    "all": "every detection is a candidate of every class (the DROW paper's public evaluation)",
    "argmax": "the detections whose most probable class is that class",
}


def report_markdown(result: EvaluationResult, m: dict, plots: dict[str, str]) -> str:
    """report.md: headline table, AP / peak-F1 across radii, distance tables, the figures."""
    head = m[radius_key(result.headline_radius)]
    lines = [
        "# DROW evaluation report", "",
        f"- data: `{m['data']}`", f"- model / detections: `{m['model']}`",
        f"- annotated frames: {m['n_frames']}; classes: {', '.join(result.classes)}; "
        f"per-class candidates: `{result.per_class}`",
        "- evaluation region: " + ("none; the whole scan is scored" if result.region is None
                                   else result.region.describe()), "",
        f"## Headline: match radius {result.headline_radius:g} m", "",
        "| class | AP | peak-F1 | EER | threshold at peak-F1 | P / R at peak-F1 | max recall "
        "| n_gt | n_det |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name in result.names:
        s = head[name]
        lines.append(f"| {name} | {_f(s['ap'])} | {_f(s['peak_f1'])} | {_f(s['eer'])} | "
                     f"{_f(s['threshold_at_peak_f1'])} | {_f(s['precision_at_peak_f1'])} / "
                     f"{_f(s['recall_at_peak_f1'])} | {_f(s.get('max_recall'))} | "
                     f"{s['n_gt']} | {s['n_det']} |")
    lines += ["", "`max recall`: the recall with every detection kept, the share of the labels "
              "that any detection matches (AP cannot pass it)."]
    for metric, title in (("ap", "AP"), ("peak_f1", "peak-F1"), ("eer", "EER")):
        lines += ["", f"## {title} by match radius", "",
                  "| radius (m) | " + " | ".join(result.names) + " |",
                  "|---" * (len(result.names) + 1) + "|"]
        for r in result.radii:
            row = m[radius_key(r)]
            lines.append(f"| {r:g} | " + " | ".join(_f(row[n][metric]) for n in result.names)
                         + " |")
    if result.distance:
        lines += ["", f"## Precision / recall by distance from the laser "
                      f"(radius {result.headline_radius:g} m)", ""]
        for name, d in result.distance.items():
            e = d.edges
            labels = [f"{e[i]:g}–{e[i + 1]:g}" for i in range(len(e) - 2)] + [f"≥{e[-2]:g}"]
            lines += [f"**{name}** at threshold {d.threshold:.3f}", "",
                      "| distance (m) | " + " | ".join(labels) + " |",
                      "|---" * (len(labels) + 1) + "|",
                      "| precision | " + " | ".join(_f(v, 2) for v in d.precision) + " |",
                      "| recall | " + " | ".join(_f(v, 2) for v in d.recall) + " |",
                      "| n_gt | " + " | ".join(str(v) for v in d.n_gt) + " |",
                      "| n_det | " + " | ".join(str(v) for v in d.n_det) + " |", ""]
    if plots:
        lines += ["", "## Figures", ""]
        for title, rel in plots.items():
            lines += [f"![{title}]({rel})", ""]
    lines += ["", "## Protocol", "",
              "A detection matches a ground-truth centre within the radius; each centre takes at "
              "most one detection; per frame the matching is a maximum-cardinality assignment "
              "among the detections kept at the threshold (exact at every threshold). Curves "
              "sweep every distinct score. AP is the trapezoid area under the raw curve, extended "
              "flat from its first point to recall 0; peak-F1 the largest 2PR/(P+R); EER "
              "(P+R)/2 where |P−R| is least. Per class: "
              + PER_CLASS_TEXT[result.per_class]
              + ", scored by score·p(class) (probs renormalised to sum 1); agnostic: all "
              "detections by their score. Frames with annotations and no objects count every "
              "detection as a false positive.", ""]
    return "\n".join(lines)
