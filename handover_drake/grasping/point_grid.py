"""Scene points bucketed on a uniform grid, and the compiled count of them in a gripper's boxes.

The planner asks, for thousands of gripper poses a plan, whether any of the gripper's boxes (`antipodal.
gripper_boxes`, in the grasp frame) holds more than a couple of scene points. Gathering each box's
points from a KD-tree's ball about it and testing them in numpy cost 0.2-1 ms a pose, most of it
building the lists of indices and numpy's per-call overhead on a few hundred points; here each box
visits only the grid cells its world-frame bounds overlap and stops counting at the first point past
the limit, compiled by numba (a few microseconds a box).
"""

from __future__ import annotations

import numba
import numpy as np

CELL_M = 0.015          # the grid's cell: a palm-sized box spans about 10 cells a side


class PointGrid:
    """Points (n, 3) sorted by their grid cell, with each cell's first index (`starts`), for `boxes_hit`."""

    def __init__(self, points: np.ndarray, cell_m: float = CELL_M):
        points = np.ascontiguousarray(np.asarray(points, float).reshape(-1, 3))
        self.n = len(points)
        self.cell_m = float(cell_m)
        self.low = points.min(axis=0) if self.n else np.zeros(3)
        cells = np.floor((points - self.low) / self.cell_m).astype(np.int64) if self.n else np.zeros((0, 3), np.int64)
        self.dims = (cells.max(axis=0) + 1) if self.n else np.ones(3, np.int64)
        flat = (cells[:, 0] * self.dims[1] + cells[:, 1]) * self.dims[2] + cells[:, 2]
        order = np.argsort(flat, kind="stable")
        self.data = points[order]
        self.starts = np.searchsorted(flat[order], np.arange(int(np.prod(self.dims)) + 1))


def boxes_hit(grid: PointGrid, R: np.ndarray, p: np.ndarray, lows: np.ndarray, highs: np.ndarray,
              max_points: int) -> np.ndarray:
    """(N,) True where a pose (R (N, 3, 3), p (N, 3)) puts more than `max_points` of the grid's points in one
    of the boxes (`lows`, `highs`: (B, 3) in the pose's frame, bounds included; or (N, B, 3), each pose its own)."""
    if not grid.n or not len(R):
        return np.zeros(len(R), bool)
    lows, highs = (np.ascontiguousarray(np.broadcast_to(b, (len(R), *np.shape(b)[-2:])), dtype=float)
                   for b in (lows, highs))
    return _boxes_hit(grid.data, grid.starts, grid.low, grid.cell_m, np.asarray(grid.dims, np.int64),
                      np.ascontiguousarray(R, dtype=float), np.ascontiguousarray(p, dtype=float), lows, highs,
                      int(max_points))


@numba.njit(cache=True)
def _boxes_hit(points, starts, low, cell, dims, R, p, lows, highs, max_points):   # pragma: no cover (compiled)
    hit = np.zeros(R.shape[0], np.bool_)
    for n in range(R.shape[0]):
        for b in range(lows.shape[1]):
            # The box's bounds in the grid: its eight corners in the world.
            lo_w = np.full(3, np.inf)
            hi_w = np.full(3, -np.inf)
            for corner in range(8):
                x = lows[n, b, 0] if corner & 1 == 0 else highs[n, b, 0]
                y = lows[n, b, 1] if corner & 2 == 0 else highs[n, b, 1]
                z = lows[n, b, 2] if corner & 4 == 0 else highs[n, b, 2]
                for a in range(3):
                    w = R[n, a, 0] * x + R[n, a, 1] * y + R[n, a, 2] * z + p[n, a]
                    lo_w[a] = min(lo_w[a], w)
                    hi_w[a] = max(hi_w[a], w)
            first = np.empty(3, np.int64)
            last = np.empty(3, np.int64)
            empty = False
            for a in range(3):
                first[a] = max(int(np.floor((lo_w[a] - low[a]) / cell)), 0)
                last[a] = min(int(np.floor((hi_w[a] - low[a]) / cell)), dims[a] - 1)
                if first[a] > last[a]:
                    empty = True
            if empty:
                continue
            count = 0
            for i in range(first[0], last[0] + 1):
                for j in range(first[1], last[1] + 1):
                    row = (i * dims[1] + j) * dims[2]
                    for k in range(starts[row + first[2]], starts[row + last[2] + 1]):
                        d0 = points[k, 0] - p[n, 0]
                        d1 = points[k, 1] - p[n, 1]
                        d2 = points[k, 2] - p[n, 2]
                        lx = d0 * R[n, 0, 0] + d1 * R[n, 1, 0] + d2 * R[n, 2, 0]
                        if lx < lows[n, b, 0] or lx > highs[n, b, 0]:
                            continue
                        ly = d0 * R[n, 0, 1] + d1 * R[n, 1, 1] + d2 * R[n, 2, 1]
                        if ly < lows[n, b, 1] or ly > highs[n, b, 1]:
                            continue
                        lz = d0 * R[n, 0, 2] + d1 * R[n, 1, 2] + d2 * R[n, 2, 2]
                        if lz < lows[n, b, 2] or lz > highs[n, b, 2]:
                            continue
                        count += 1
                        if count > max_points:
                            break
                    if count > max_points:
                        break
                if count > max_points:
                    break
            if count > max_points:
                hit[n] = True
                break
    return hit
