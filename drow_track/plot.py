"""Trajectory plot of a tracks file (PNG)."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .io_jsonl import ScanRecord  # noqa: E402


def plot_tracks(records: list[dict], path: str | Path, scans: list[ScanRecord] | None = None) -> None:
    """Draw each track's path (coloured per id, labelled at its end) over the detections."""
    fig, ax = plt.subplots(figsize=(7, 7))
    if scans:
        xs = [d.x for s in scans for d in s.detections]
        ys = [d.y for s in scans for d in s.detections]
        ax.scatter(xs, ys, s=2, c="0.75", label="detections")
    paths: dict[int, list[tuple[float, float]]] = defaultdict(list)
    cls: dict[int, str] = {}
    for rec in records:
        for t in rec["tracks"]:
            paths[t["id"]].append((t["x"], t["y"]))
            cls[t["id"]] = t["class"]
    for tid, pts in sorted(paths.items()):
        x, y = zip(*pts)
        (line,) = ax.plot(x, y, lw=1.5)
        ax.text(x[-1], y[-1], f"{tid} {cls[tid]}", fontsize=7, color=line.get_color())
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x in odom (m)")
    ax.set_ylabel("y in odom (m)")
    ax.set_title(f"{len(paths)} tracks")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
