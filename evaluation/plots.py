"""PNG figures of an evaluation (matplotlib, Agg backend; no display needed).

- ``pr_curves.png``: one panel per class and the class-agnostic one at the headline radius
  (the paper's Fig. 4 layout), peak-F1 and EER points marked;
- ``pr_radii.png``: the same panels with one curve per match radius;
- ``pr_distance.png``: precision and recall against the distance from the laser at a fixed
  threshold, with the number of ground-truth centres per bin.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from evaluation.pr import (AGNOSTIC, PRCurve, average_precision, equal_error_rate,  # noqa: E402
                           peak_f1)

COLOURS = {"wheelchair": "#1f77b4", "walker": "#ff7f0e", "person": "#2ca02c", AGNOSTIC: "#444444"}


def _panel_names(result) -> list[str]:
    return [*result.classes, AGNOSTIC]


def _axes(n: int, title: str):
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.4), squeeze=False)
    fig.suptitle(title)
    return fig, axes[0]


def _style_pr(ax, name: str) -> None:
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_title(name)
    ax.grid(alpha=0.3)
    ax.set_aspect("equal")


def _draw(ax, c: PRCurve, colour: str, label: str, marks: bool) -> None:
    if c.n_gt == 0 or len(c) == 0:
        ax.text(0.5, 0.5, "no ground truth" if c.n_gt == 0 else "no detections",
                ha="center", va="center", transform=ax.transAxes, color="grey")
        return
    r = np.concatenate([[0.0], c.recall])
    p = np.concatenate([c.precision[:1], c.precision])
    ax.plot(r, p, color=colour, label=label, lw=1.6)
    if marks:
        f1, k = peak_f1(c)
        eer, e = equal_error_rate(c)
        if k is not None:  # no marker where no point has a true positive
            ax.plot(c.recall[k], c.precision[k], "o", color=colour, ms=7, mfc="none", mew=1.5,
                    label=f"peak-F1 at t={c.thresholds[k]:.2f}", zorder=3)
        if e is not None:
            ax.plot(c.recall[e], c.precision[e], "s", color=colour, ms=6, mfc="none", mew=1.5,
                    label=f"EER {eer:.3f} at t={c.thresholds[e]:.2f}", zorder=3)


def _label(c: PRCurve, prefix: str = "") -> str:
    ap = average_precision(c)
    f1, _ = peak_f1(c)
    return f"{prefix}AP {ap:.3f}, F1 {f1:.3f}" if ap is not None else f"{prefix}no GT"


def plot_pr_curves(result, path: Path) -> Path:
    """Per class and agnostic PR curves at the headline radius."""
    names = _panel_names(result)
    r = result.headline_radius
    fig, axes = _axes(len(names), f"Precision-recall, match radius {r:g} m, "
                                  f"{result.n_frames} frames")
    for ax, name in zip(axes, names):
        c = result.curves[name][r]
        _draw(ax, c, COLOURS[name], _label(c), marks=True)
        _style_pr(ax, f"{name} (n_gt {c.n_gt})")
        if ax.lines:  # below the axes: inside, it would hide the markers near the corners
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # "tight": keep the legends below the axes
    plt.close(fig)
    return path


def plot_pr_radii(result, path: Path) -> Path:
    """Per class and agnostic PR curves, one per match radius."""
    names = _panel_names(result)
    cmap = plt.get_cmap("viridis")
    fig, axes = _axes(len(names), "Precision-recall by match radius")
    for ax, name in zip(axes, names):
        for i, r in enumerate(result.radii):
            c = result.curves[name][r]
            colour = cmap(i / max(1, len(result.radii) - 1))
            _draw(ax, c, colour, _label(c, f"{r:g} m: "), marks=False)
        _style_pr(ax, name)
        if ax.lines:
            ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_distance(result, path: Path) -> Path:
    """Precision and recall against distance from the laser at each curve's fixed threshold."""
    names = [n for n in _panel_names(result) if n in result.distance]
    fig, axes = _axes(max(1, len(names)), f"Precision / recall by distance, match radius "
                                          f"{result.headline_radius:g} m")
    for ax, name in zip(axes, names):
        d = result.distance[name]
        centres = 0.5 * (d.edges[:-1] + d.edges[1:])
        width = np.diff(d.edges)
        counts = ax.twinx()
        counts.bar(centres, d.n_gt, width=width * 0.9, color="grey", alpha=0.18)
        counts.set_ylabel("ground-truth centres per bin", color="grey")
        ax.set_zorder(counts.get_zorder() + 1)
        ax.patch.set_visible(False)
        ax.plot(centres, d.precision, "o-", color=COLOURS[name], label="precision")
        ax.plot(centres, d.recall, "s--", color=COLOURS[name], label="recall", alpha=0.8)
        ax.set_ylim(0, 1.02)
        ax.set_xlim(d.edges[0], d.edges[-1])
        ax.set_xlabel(f"distance from the laser (m; last bin ≥ {d.edges[-2]:g})")
        ax.set_title(f"{name}, t = {d.threshold:.2f}")
        ax.grid(alpha=0.3)
        ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_plots(result, out_dir: str | Path) -> dict[str, str]:
    """All figures into `out_dir`; returns title -> file name (relative to `out_dir`)."""
    out_dir = Path(out_dir)
    done = {
        "Precision-recall per class": plot_pr_curves(result, out_dir / "pr_curves.png").name,
        "Precision-recall by match radius": plot_pr_radii(result, out_dir / "pr_radii.png").name,
    }
    if result.distance:
        done["Precision / recall by distance"] = plot_distance(
            result, out_dir / "pr_distance.png").name
    return done
