"""Where the scored detections and tracks lie against the objects: what a false positive is.

`drow-eval compare` says how much tracking buys; this says where its false positives come from.
At a mode's operating point (its agnostic peak-F1 threshold), every scored detection or track
of a scan with full ground truth is put by its distance to the nearest object in view, labelled
or not (the unlabelled ones: occluded or far, don't care for the AP):

- ``on_object``: within the match radius of one (right, or a second one on the same object);
- ``near_<class>``: farther than the radius but within `near_m` of an object of that class
  (a big object's centre misplaced, or a part of it taken for another object: a walker's
  user's legs called a person);
- ``away``: farther than `near_m` from every object (clutter: walls, furniture).

A tracker that keeps a misplaced detection alive shows it here as more ``near_*`` items per
scan than the single-scan side, at the same operating point.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from drow_detect.data.ground_truth import GtFrame
from drow_detect.data.region import Region
from evaluation.frames import DetArrays, region_keep
from evaluation.matching import distances

NEAR_M = 1.2
"""Up to this far (m) from an object an item counts as near it: half a wheelchair's length plus
a user's legs behind a walker, with room for the detector's misplacing."""


@dataclass(frozen=True)
class SourceCounts:
    """Items of one mode by where they lie (`categories`) over `frames` scored scans."""

    threshold: float
    frames: int
    counts: dict[str, int]
    radius: float
    near_m: float

    def to_json(self) -> dict:
        per_scan = {k: v / self.frames for k, v in self.counts.items()} if self.frames else {}
        return {"threshold": self.threshold, "radius": self.radius, "near_m": self.near_m,
                "frames": self.frames, "counts": dict(self.counts), "per_scan": per_scan}


def categories(classes: Sequence[str]) -> list[str]:
    """The categories in report order (`near_other`: near an object of a class not among
    `classes`, so that no item is called clutter for the class set it was counted with)."""
    return ["on_object", *(f"near_{c}" for c in classes), "near_other", "away"]


def classify(det: DetArrays, truth: GtFrame, threshold: float, radius: float,
             classes: Sequence[str], region: Region | None = None, near_m: float = NEAR_M
             ) -> dict[str, int]:
    """One scan's items scored at least `threshold` (and inside `region`, where there is one),
    counted by the category of their nearest object (see the module doc)."""
    out = dict.fromkeys(categories(classes), 0)
    keep = det.score >= threshold
    if region is not None and len(det.xy):
        keep &= region_keep(region, det.xy)
    xy = det.xy[keep]
    if not len(xy):
        return out
    objs = [*truth.objects, *truth.unlabelled]
    if not objs:
        out["away"] += len(xy)
        return out
    d = distances(xy, np.array([[o.x, o.y] for o in objs], dtype=float))
    k = d.argmin(axis=1)
    dmin = d[np.arange(len(xy)), k]
    for dist, j in zip(dmin.tolist(), k.tolist()):
        if dist <= radius:
            out["on_object"] += 1
        elif dist <= near_m:
            key = f"near_{objs[j].cls}"
            out[key if key in out else "near_other"] += 1
        else:
            out["away"] += 1
    return out


def sources(frames: Iterable[tuple[DetArrays, GtFrame | None, Region | None]], threshold: float,
            radius: float, classes: Sequence[str], near_m: float = NEAR_M) -> SourceCounts:
    """`classify` summed over (items, full ground truth, evaluation region) per scan; scans
    without full ground truth are skipped (without the unlabelled objects an item near one
    would look like clutter)."""
    total = dict.fromkeys(categories(classes), 0)
    n = 0
    for det, truth, region in frames:
        if truth is None:
            continue
        n += 1
        for key, v in classify(det, truth, threshold, radius, classes, region, near_m).items():
            total[key] += v
    return SourceCounts(float(threshold), n, total, float(radius), float(near_m))


def report_lines(block: Mapping[str, Mapping], radius: float) -> list[str]:
    """report.md's table of `compare`'s `false_positive_sources` block (items per scan; the
    columns are the block's categories, in `categories` order)."""
    first = next(iter(block.values()), {})
    cats = list(first.get("counts", {}))
    near = first.get("near_m", NEAR_M)
    lines = ["", f"Where the scored items lie, at each side's agnostic peak-F1 threshold (items per "
             f"scan by their nearest object in view, labelled or not: `on_object` within "
             f"{radius:g} m, `near_<class>` within {near:g} m of one of that class, `away` "
             "farther from every object; `evaluation.fp_sources`):", "",
             "| side | threshold | " + " | ".join(cats) + " |", "|---|---|" + "---|" * len(cats)]
    for mode, b in block.items():
        lines.append(f"| {mode} | {b['threshold']:.3f} | " + " | ".join(
            f"{b['per_scan'].get(c, 0.0):.3f}" for c in cats) + " |")
    return lines
