"""Builders shared by the evaluation tests: annotations and detections from Cartesian points."""

from __future__ import annotations

import math

import numpy as np

from drow_detect.data.ground_truth import CLASSES, Annotations
from evaluation.frames import DetArrays


def annotations(seq: int, objects: dict[str, list[tuple[float, float]]]) -> Annotations:
    """Annotations of every class (empty where not given) from laser-frame (x, y) centres."""
    return Annotations(seq, {c: np.array([[math.hypot(x, y), math.atan2(y, x)]
                                          for x, y in objects.get(c, [])]).reshape(-1, 2)
                             for c in CLASSES})


def dets(*items: tuple) -> DetArrays:
    """DetArrays from (x, y, score, class[, probs dict]) tuples."""
    if not items:
        return DetArrays.empty()
    probs = np.full((len(items), len(CLASSES)), np.nan)
    for i, it in enumerate(items):
        if len(it) > 4:
            probs[i] = [it[4].get(c, 0.0) for c in CLASSES]
    return DetArrays(np.array([[it[0], it[1]] for it in items], dtype=float),
                     np.array([it[2] for it in items], dtype=float),
                     tuple(it[3] for it in items), probs)


# The hand-worked example (radius 0.5 m). Frame A: wheelchair W1 (2, 0), walker K1 (4, 0);
# frame B: wheelchair W2 (3, 1); frame C: annotated, no objects.
#   d1 A (2.1, 0.0) 0.9 wheelchair             -> W1
#   d2 A (2.0, 0.2) 0.8 wheelchair             duplicate of W1 -> FP
#   d3 A (4.0, 0.1) 0.6 wheelchair, p = .5/.5  on the walker: agnostic TP, wheelchair FP
#   d4 B (3.0, 1.2) 0.8 wheelchair             -> W2 (ties with d2)
#   d5 C (1.0, 1.0) 0.7 walker                 frame without objects -> FP
HAND_FRAMES = [
    ("A", annotations(1, {"wheelchair": [(2.0, 0.0)], "walker": [(4.0, 0.0)]}),
     dets((2.1, 0.0, 0.9, "wheelchair"), (2.0, 0.2, 0.8, "wheelchair"),
          (4.0, 0.1, 0.6, "wheelchair", {"wheelchair": 0.5, "walker": 0.5}))),
    ("B", annotations(2, {"wheelchair": [(3.0, 1.0)]}), dets((3.0, 1.2, 0.8, "wheelchair"))),
    ("C", annotations(3, {}), dets((1.0, 1.0, 0.7, "walker"))),
]
