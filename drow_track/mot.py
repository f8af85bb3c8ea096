"""CLEAR MOT (MOTA, MOTP, ID switches, fragmentations) and IDF1 with `motmetrics`."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .scenarios import Scenario
from .types import Track

METRICS = ("mota", "motp", "num_switches", "num_fragmentations", "idf1")


def mot_metrics(
    scenario: Scenario, frames: Sequence[Sequence[Track]], max_dist: float = 0.5
) -> dict[str, float]:
    """Score per-scan tracks against the scenario's truth; MOTP is the mean match distance (m)."""
    import motmetrics as mm  # heavy (pandas); only needed here

    if len(frames) != len(scenario.stamps):
        raise ValueError(f"{len(frames)} track frames for {len(scenario.stamps)} scans")
    acc = mm.MOTAccumulator(auto_id=True)
    for k, tracks in enumerate(frames):
        gt = scenario.truth[:, k]
        gt_ids = [i for i in range(len(gt)) if np.isfinite(gt[i]).all()]
        hyp = np.array([t.position for t in tracks]).reshape(-1, 2)
        d = np.linalg.norm(gt[gt_ids][:, None, :] - hyp[None, :, :], axis=-1)
        d[d > max_dist] = np.nan
        acc.update(gt_ids, [t.id for t in tracks], d)
    summary = mm.metrics.create().compute(acc, metrics=list(METRICS), name="run")
    return {m: float(summary[m].iloc[0]) for m in METRICS}
