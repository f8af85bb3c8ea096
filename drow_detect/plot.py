"""Draw a scan with its detections (and annotations, when known) to a PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drow_detect.data.ground_truth import Annotations  # noqa: E402
from drow_detect.detector import Detection  # noqa: E402
from drow_detect.scan import Scan  # noqa: E402

CLASS_COLOURS = {"wheelchair": "tab:blue", "walker": "tab:orange", "person": "tab:green"}


def plot_detections(path: str | Path, scan: Scan, detections: Sequence[Detection],
                    annotations: Annotations | None = None, min_score: float = 0.0,
                    title: str | None = None) -> Path:
    """Scan points (laser frame), detections by class (marker size = score), annotated centres."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 7))
    pts = scan.points()
    ax.scatter(pts[:, 0], pts[:, 1], s=2, c="0.3", label="laser returns")
    ax.plot([0], [0], marker=(3, 0, -90), ms=12, c="k")
    if annotations is not None:
        for cls in annotations.centres:
            xy = annotations.xy(cls)
            if len(xy):
                ax.scatter(xy[:, 0], xy[:, 1], s=300, facecolors="none",
                           edgecolors=CLASS_COLOURS.get(cls, "k"), linewidths=1.5,
                           label=f"annotated {cls}")
    for cls in CLASS_COLOURS:
        ds = [d for d in detections if d.cls == cls and d.score >= min_score]
        if ds:
            ax.scatter([d.x for d in ds], [d.y for d in ds], marker="x",
                       s=[30 + 120 * d.score for d in ds], c=CLASS_COLOURS[cls],
                       label=f"detected {cls}")
    if len(pts):
        lim = min(float(np.percentile(np.abs(pts), 98)) + 1.0, 15.0)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, forward)")
    ax.set_ylabel("y (m, left)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or f"{scan.frame_id} seq {scan.seq} t={scan.stamp:.2f} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
