"""Pictures of simulated scans: the scan with its ground truth, and the area seen from above."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drow_detect.config import LabelConfig  # noqa: E402
from evaluation.sim.simulator import Recording, SimFrame  # noqa: E402

CLASS_COLOURS = {"wheelchair": "tab:red", "walker": "tab:green", "person": "tab:blue"}
CLASS_RADIUS = dict(LabelConfig().radius)  # the detector's default training-label radii


def plot_frame(frame: SimFrame, path: str | Path, recording: Recording | None = None,
               agent_primitives: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """Draw the scan (laser frame) with its ground truth; with `recording`, also the area map
    (agents drawn from `agent_primitives`, the recording's state at that scan; default: now)."""
    path = Path(path)
    ncols = 2 if recording is not None else 1
    # constrained layout solves the title/label spacing at draw time, after the equal-aspect axes
    # have their final boxes (tight_layout's one pass left the left panel's title cut off)
    fig, axes = plt.subplots(1, ncols, figsize=(8 * ncols, 8), squeeze=False, layout="constrained")
    fig.get_layout_engine().set(h_pad=0.15, w_pad=0.15)  # inches kept clear around the panels
    ax = axes[0, 0]
    scan = frame.scan
    pts = scan.points()
    ax.scatter(pts[:, 0], pts[:, 1], s=2, c="k", label="returns")
    a = scan.angles[~scan.valid]
    ax.scatter(np.cos(a) * 0.3, np.sin(a) * 0.3, s=1, c="tab:orange", label="no return (drawn at 0.3 m)")
    for ang in (scan.angle_min, scan.angle_max):
        ax.plot([0, 10 * math.cos(ang)], [0, 10 * math.sin(ang)], c="0.8", lw=0.8)
    for o in frame.gt.objects:
        col = CLASS_COLOURS[o.cls]
        ax.add_patch(plt.Circle((o.x, o.y), CLASS_RADIUS[o.cls], fill=False, ec=col, lw=1.2))
        ax.arrow(o.x, o.y, o.vx, o.vy, color=col, width=0.01, head_width=0.08)
        ax.annotate(f"{o.cls[:2]}{o.id}", (o.x, o.y), xytext=(6, 6), textcoords="offset points",
                    color=col, fontsize=8, annotation_clip=True, clip_on=True)
    ax.plot([0], [0], marker=">", c="m", ms=10)
    lim = 10.0
    ax.set_xlim(-3, lim)
    ax.set_ylim(-lim / 1.5, lim / 1.5)
    ax.set_aspect("equal")
    ax.set_title(f"seq {scan.seq}  t {scan.stamp:.3f}  {len(frame.gt.objects)} objects"
                 f"{'  (annotated)' if frame.annotated else ''}")
    ax.set_xlabel("x (m, laser frame)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="lower left", fontsize=8)
    if recording is not None:
        ax = axes[0, 1]
        w = recording.world
        for x0, y0, x1, y1 in w.segments:
            ax.plot([x0, x1], [y0, y1], c="k", lw=0.8)
        for x, y, r in w.circles:
            ax.add_patch(plt.Circle((x, y), r, color="0.3"))
        ac, asg = agent_primitives if agent_primitives is not None else recording.agents.primitives()
        owner_cls = recording.agents.cls
        for (x, y, r), o in zip(ac, recording.agents.c_owner):
            ax.add_patch(plt.Circle((x, y), r, color=CLASS_COLOURS[owner_cls[o]]))
        for (x0, y0, x1, y1), o in zip(asg, recording.agents.s_owner):
            ax.plot([x0, x1], [y0, y1], c=CLASS_COLOURS[owner_cls[o]], lw=1.5)
        lx, ly, lyaw = frame.laser_pose
        c, s = math.cos(lyaw), math.sin(lyaw)
        wp = np.stack([lx + c * pts[:, 0] - s * pts[:, 1], ly + s * pts[:, 0] + c * pts[:, 1]], 1)
        ax.scatter(wp[:, 0], wp[:, 1], s=1, c="m")
        ax.plot([lx], [ly], marker="o", c="m")
        ax.set_aspect("equal")
        ax.set_title(f"{recording.stem}: {w.kind} (area frame)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
