"""What a drow-run saw, as one PNG: the scans' returns in odom (the map), every confirmed track's
path coloured by its class, an arrow for its last velocity (one second of motion), and the
detections kept from the tracker as static structure (`fusion.static_structure`). drow-track,
which has no scans, draws the same figure over its detections."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from drow_detect.poses import transform_points  # noqa: E402
from drow_track.types import Track  # noqa: E402
from fusion.messages import DEFAULT_COLOURS, UNKNOWN_COLOUR  # noqa: E402

if TYPE_CHECKING:  # the pipeline loads torch; drow-track draws without it
    from fusion.pipeline import StepResult


@dataclass
class RunPicture:
    """Collects what the figure needs while a run goes; `draw` writes it."""

    map_every: int = 10
    """Every this many scans of a laser, its returns join the map."""
    max_map_points: int = 200_000
    map_label: str = "laser returns (map)"
    map_xy: list[np.ndarray] = field(default_factory=list)
    paths: dict[int, list[tuple[float, float]]] = field(default_factory=dict)
    last: dict[int, tuple[float, float, float, float, str]] = field(default_factory=dict)
    withheld: list[tuple[float, float]] = field(default_factory=list)
    max_withheld: int = 50_000
    _n: dict[str, int] = field(default_factory=dict)
    _map_points: int = 0

    def add(self, r: StepResult) -> None:
        k = self._n.get(r.topic, 0)
        self._n[r.topic] = k + 1
        if k % self.map_every == 0 and self._map_points < self.max_map_points:
            self.add_points(transform_points(r.laser_pose, r.scan.points()))
        if len(self.withheld) < self.max_withheld:
            self.withheld += [(d.x, d.y) for d in r.withheld]
        self.add_tracks(r.tracks)

    def add_tracks(self, tracks: Iterable[Track]) -> None:
        """One step's tracks (odom): their paths grow, their last state and class are kept."""
        for t in tracks:
            self.paths.setdefault(t.id, []).append((float(t.state[0]), float(t.state[1])))
            self.last[t.id] = (*(float(v) for v in t.state), t.class_name)

    def add_points(self, xy: np.ndarray) -> None:
        """Points (odom, (n, 2)) for the map: drow-track's detections, where it has no scans."""
        if self._map_points < self.max_map_points and len(xy):
            self.map_xy.append(np.asarray(xy, dtype=float).reshape(-1, 2))
            self._map_points += len(self.map_xy[-1])

    def draw(self, path: str | Path, title: str = "") -> None:
        fig, ax = plt.subplots(figsize=(8, 8))
        if self.map_xy:
            m = np.concatenate(self.map_xy)
            ax.scatter(m[:, 0], m[:, 1], s=0.5, c="0.6", lw=0, label=self.map_label)
        if self.withheld:
            w = np.array(self.withheld)
            ax.scatter(w[:, 0], w[:, 1], s=6, c="0.2", marker="x", lw=0.5,
                       label=f"detections on static structure ({len(w)}"
                             f"{'+' if len(w) >= self.max_withheld else ''}), no track started")
        seen: set[str] = set()
        for tid, pts in sorted(self.paths.items()):
            x, y, vx, vy, cls = self.last[tid]
            colour = DEFAULT_COLOURS.get(cls, UNKNOWN_COLOUR)
            xy = np.array(pts)
            ax.plot(xy[:, 0], xy[:, 1], lw=1.2, color=colour,
                    label=cls if cls not in seen else None)
            seen.add(cls)
            ax.annotate("", xy=(x + vx, y + vy), xytext=(x, y),
                        arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2})
            ax.text(x, y, f" {tid}", fontsize=7, color=colour)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x in odom (m)")
        ax.set_ylabel("y in odom (m)")
        ax.set_title(title or f"{len(self.paths)} tracks; arrows: 1 s of motion")
        legend = ax.legend(loc="upper right", fontsize=8)
        for handle in legend.legend_handles:  # the map's dots and the crosses, both legible
            if hasattr(handle, "set_sizes"):
                handle.set_sizes([16])
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
        plt.close(fig)
