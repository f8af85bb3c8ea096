"""Where things can move: a clearance grid of the static world and goal-directed path fields.

The fine grid holds, per cell, the distance to the nearest wall or furniture footprint (for
collision checks). A coarse grid of cells with enough clearance, restricted to its largest
connected part, is a graph; a Dijkstra field per goal gives every cell its path length to the goal,
and a mover steps towards the lowest-cost cell around it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra


class NavGrid:
    """Clearance map (m) on a regular grid with origin (x0, y0) and cell size `res`."""

    def __init__(self, x0: float, y0: float, res: float, blocked: np.ndarray) -> None:
        self.x0, self.y0, self.res = float(x0), float(y0), float(res)
        self.blocked = blocked
        self.clearance = (ndimage.distance_transform_edt(~blocked) * res).astype(np.float64)
        self.clearance[blocked] = 0.0

    @property
    def shape(self) -> tuple[int, int]:
        return self.blocked.shape  # (rows: y, cols: x)

    def cell(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.x0) / self.res).astype(np.intp)
        row = np.floor((xy[:, 1] - self.y0) / self.res).astype(np.intp)
        return row, col

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        """Clearance at points (n, 2); 0 outside the grid."""
        row, col = self.cell(xy)
        h, w = self.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.zeros(row.size)
        out[inside] = self.clearance[row[inside], col[inside]]
        return out


class Planner:
    """Path fields over the coarse free grid; goals are coarse cells."""

    WINDOW = 2  # look this many cells around for the next step (5 x 5)

    def __init__(self, grid: NavGrid, res: float, clearance: float) -> None:
        self.grid = grid
        self.res = float(res)
        h = int(math.ceil(grid.shape[0] * grid.res / res))
        w = int(math.ceil(grid.shape[1] * grid.res / res))
        cy = grid.y0 + (np.arange(h) + 0.5) * res
        cx = grid.x0 + (np.arange(w) + 0.5) * res
        gx, gy = np.meshgrid(cx, cy)
        free = (grid.clearance_at(np.stack([gx.ravel(), gy.ravel()], 1)) >= clearance).reshape(h, w)
        labels, n = ndimage.label(free, structure=np.ones((3, 3)))
        if n == 0:
            raise ValueError("planner: no free space with the requested clearance")
        sizes = ndimage.sum(free, labels, index=np.arange(1, n + 1))
        free = labels == (1 + int(np.argmax(sizes)))
        self.free = free
        self.shape = (h, w)
        self.node = np.full((h, w), -1, np.intp)
        self.node[free] = np.arange(int(free.sum()))
        rows, cols = np.nonzero(free)
        self.node_xy = np.stack([cx[cols], cy[rows]], axis=1)
        self._graph = self._build_graph(free)
        self._fields: dict[int, np.ndarray] = {}
        self._pad = np.full((h + 2 * self.WINDOW, w + 2 * self.WINDOW), -1, np.intp)
        self._pad[self.WINDOW:-self.WINDOW, self.WINDOW:-self.WINDOW] = self.node
        self.x0, self.y0 = grid.x0, grid.y0

    def _build_graph(self, free: np.ndarray):
        h, w = free.shape
        src, dst, wt = [], [], []
        for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
            a = free[max(0, -dr):h - max(0, dr), max(0, -dc):w - max(0, dc)]
            r0, c0 = max(0, -dr), max(0, -dc)
            b = free[r0 + dr:r0 + dr + a.shape[0], c0 + dc:c0 + dc + a.shape[1]]
            ok = a & b
            if dr and dc:  # diagonal: no corner cutting
                s1 = free[r0 + dr:r0 + dr + a.shape[0], c0:c0 + a.shape[1]]
                s2 = free[r0:r0 + a.shape[0], c0 + dc:c0 + dc + a.shape[1]]
                ok &= s1 & s2
            rr, cc = np.nonzero(ok)
            rr, cc = rr + r0, cc + c0
            src.append(self.node[rr, cc])
            dst.append(self.node[rr + dr, cc + dc])
            wt.append(np.full(rr.size, math.hypot(dr, dc) * self.res))
        n = int(free.sum())
        return coo_matrix((np.concatenate(wt), (np.concatenate(src), np.concatenate(dst))),
                          shape=(n, n)).tocsr()

    @property
    def n_nodes(self) -> int:
        return int(self.node_xy.shape[0])

    def field(self, goal: int) -> np.ndarray:
        """Path length (m) from every node to node `goal` (cached)."""
        f = self._fields.get(goal)
        if f is None:
            f = dijkstra(self._graph, directed=False, indices=goal)
            self._fields[goal] = f
        return f

    def node_at(self, xy: np.ndarray) -> np.ndarray:
        """Coarse node under points (n, 2), -1 where not free."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        col = np.floor((xy[:, 0] - self.x0) / self.res).astype(np.intp)
        row = np.floor((xy[:, 1] - self.y0) / self.res).astype(np.intp)
        h, w = self.shape
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.full(row.size, -1, np.intp)
        out[inside] = self.node[row[inside], col[inside]]
        return out

    def step_target(self, xy: np.ndarray, goal: int) -> np.ndarray:
        """Where to head next from point xy (2,) towards node `goal`: the lowest-cost node in the
        5 x 5 cells around, or the goal itself when close."""
        gxy = self.node_xy[goal]
        if math.hypot(gxy[0] - xy[0], gxy[1] - xy[1]) < 2.0 * self.res * self.WINDOW:
            return gxy
        f = self.field(goal)
        col = int((xy[0] - self.x0) // self.res)
        row = int((xy[1] - self.y0) // self.res)
        h, w = self.shape
        if not (0 <= row < h and 0 <= col < w):
            return gxy
        win = self._pad[row:row + 2 * self.WINDOW + 1, col:col + 2 * self.WINDOW + 1].ravel()
        ok = win >= 0
        if not ok.any():
            return gxy
        nodes = win[ok]
        cost = f[nodes]
        best = int(np.argmin(cost))
        if not math.isfinite(cost[best]):
            return gxy
        return self.node_xy[nodes[best]]

    def path_length(self, xy: np.ndarray, goal: int) -> float:
        n = int(self.node_at(xy)[0])
        return float(self.field(goal)[n]) if n >= 0 else math.inf
