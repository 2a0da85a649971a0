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
        self.order = order                       # data[k] is points[order[k]], the given points' k-th in cell order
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


def farthest_partners(grid: PointGrid, normals: np.ndarray, firsts: np.ndarray, centres: np.ndarray,
                      radius_m: float, cone: float, min_m: float, max_m: float) -> tuple[np.ndarray, np.ndarray]:
    """For each first contact `firsts[s]` (an index into the points the grid was built from, with outward
    `normals`), the farthest point within `radius_m` of one of its `centres[s]` (a line into the object,
    (m, c, 3)), between `min_m` and `max_m` from it, whose direction from the first lies in both normals'
    friction cones (cosine at least `cone`): (partner index or -1 (m,), the mean of the two cosines (m,)).
    The lowest index wins a tie, as numpy's argmax over the sorted neighbours does."""
    if not grid.n or not len(firsts):
        return np.full(len(firsts), -1), np.zeros(len(firsts))
    return _farthest_partners(grid.data, grid.order, grid.starts, grid.low, grid.cell_m,
                              np.asarray(grid.dims, np.int64), np.ascontiguousarray(normals, dtype=float),
                              np.asarray(firsts, np.int64), np.ascontiguousarray(centres, dtype=float),
                              float(radius_m), float(cone), float(min_m), float(max_m))


@numba.njit(cache=True)
def _farthest_partners(data, order, starts, low, cell, dims, normals, firsts, centres, radius, cone, min_m,
                       max_m):   # pragma: no cover (compiled)
    partners = np.full(firsts.shape[0], -1)
    alignment = np.zeros(firsts.shape[0])
    first_point = np.empty(3)
    seen = np.full(data.shape[0], -1)
    where = np.empty(data.shape[0], np.int64)
    for k in range(data.shape[0]):
        where[order[k]] = k
    for s in range(firsts.shape[0]):
        i = firsts[s]
        first_point[:] = data[where[i]]
        best, best_j, best_a = -1.0, -1, 0.0
        for c in range(centres.shape[1]):
            lo = np.empty(3, np.int64)
            hi = np.empty(3, np.int64)
            empty = False
            for a in range(3):
                lo[a] = max(int(np.floor((centres[s, c, a] - radius - low[a]) / cell)), 0)
                hi[a] = min(int(np.floor((centres[s, c, a] + radius - low[a]) / cell)), dims[a] - 1)
                if lo[a] > hi[a]:
                    empty = True
            if empty:
                continue
            for x in range(lo[0], hi[0] + 1):
                for y in range(lo[1], hi[1] + 1):
                    row = (x * dims[1] + y) * dims[2]
                    for k in range(starts[row + lo[2]], starts[row + hi[2] + 1]):
                        if seen[k] == s:
                            continue
                        e0 = data[k, 0] - centres[s, c, 0]
                        e1 = data[k, 1] - centres[s, c, 1]
                        e2 = data[k, 2] - centres[s, c, 2]
                        if e0 * e0 + e1 * e1 + e2 * e2 > radius * radius:
                            continue
                        seen[k] = s
                        d0 = data[k, 0] - first_point[0]
                        d1 = data[k, 1] - first_point[1]
                        d2 = data[k, 2] - first_point[2]
                        distance = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                        if distance < min_m or distance > max_m:
                            continue
                        scale = max(distance, 1e-12)
                        u0, u1, u2 = d0 / scale, d1 / scale, d2 / scale
                        j = order[k]
                        a1 = -(u0 * normals[i, 0] + u1 * normals[i, 1] + u2 * normals[i, 2])
                        a2 = normals[j, 0] * u0 + normals[j, 1] * u1 + normals[j, 2] * u2
                        if a1 >= cone and a2 >= cone and (distance > best or (distance == best and j < best_j)):
                            best, best_j, best_a = distance, j, 0.5 * (a1 + a2)
        partners[s] = best_j
        alignment[s] = best_a
    return partners, alignment
