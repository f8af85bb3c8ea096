"""Tiny synthetic annotated DROW data for tests: a wall with disc-shaped wheelchairs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from drow_detect.data.drow_dataset import DrowRecordingWriter
from drow_detect.data.ground_truth import Annotations
from drow_detect.scan import DROW_N_BEAMS, Scan


def synthetic_split(folder: Path, n_scans: int, seed: int) -> Path:
    """Scans of a wall at 6 m with disc-shaped objects (r 0.3 m) annotated as wheelchairs."""
    rng = np.random.default_rng(seed)
    ref = Scan.drow(np.zeros(DROW_N_BEAMS))
    with DrowRecordingWriter(folder, f"synthetic-{seed}") as w:
        for i in range(n_scans):
            r = np.full(DROW_N_BEAMS, 6.0) + rng.normal(0, 0.01, DROW_N_BEAMS)
            centres = []
            for _ in range(2):
                ro, po = rng.uniform(1.5, 4.5), rng.uniform(-1.5, 1.5)
                cx, cy = ro * math.cos(po), ro * math.sin(po)
                a = ref.angles
                # ray/disc intersection: distance along each beam to a disc of radius 0.3
                b = cx * np.cos(a) + cy * np.sin(a)
                c = cx * cx + cy * cy - 0.09
                disc = b * b - c
                hit = (disc > 0) & (b > 0)
                r = np.where(hit, np.minimum(r, b - np.sqrt(np.where(hit, disc, 0))), r)
                centres.append((ro, po))
            ann = Annotations(i, {"wheelchair": np.array(centres), "walker": np.zeros((0, 2)),
                                  "person": np.zeros((0, 2))})
            w.add(Scan.drow(r, stamp=i * 0.08, seq=i), annotations=ann)
    return folder


