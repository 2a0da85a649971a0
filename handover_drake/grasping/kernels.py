"""The planner's and the controller's compiled kernels (numba), compiled ahead of the first request.

numba compiles each kernel on its first call and caches the machine code beside the module
(`__pycache__/*.nbi`, `*.nbc`; where the package is read-only, in `NUMBA_CACHE_DIR`). Compiling
them all takes about 45 s on 2 cores, once per install; loading them from the cache about
a second. `scripts/setup.sh` runs `python -m handover_drake.grasping.kernels` after installing, and
the planner's systems call `compile_kernels` at construction, so no request pays for either.
"""

from __future__ import annotations

import time

import numpy as np


def compile_kernels() -> float:
    """Call every kernel once on a tiny input (compiling it, or loading it from the cache); the seconds taken."""
    from handover_drake.arm_model import _free_of_itself, _kinematics
    from handover_drake.grasping.grasp_quality import _pressure
    from handover_drake.grasping.point_grid import (
        PointGrid,
        boxes_hit,
        farthest_partners,
    )
    from handover_drake.grasping.ur5e_ik import forward, inverse, points_many
    from handover_drake.rmp import controller_step
    from handover_drake.rmp.kernels import warm_up

    start = time.perf_counter()
    points = np.random.default_rng(0).uniform(-0.02, 0.02, (50, 3))
    grid = PointGrid(points)
    boxes_hit(grid, np.eye(3)[None], np.zeros((1, 3)), -np.ones((1, 3)), np.ones((1, 3)), 2)
    farthest_partners(grid, points, np.array([0]), points[None, :2], 0.003, 0.6, 0.004, 0.08)
    inverse(forward(np.full(6, 0.5)))
    points_many(np.zeros((1, 6)), np.array([6]), np.zeros((1, 3)))
    index = np.array([0], np.int64)
    _free_of_itself(np.zeros((1, 8, 3)), np.ones(3), index, index + 1, index, 2, index + 2, np.ones((1, 3)),
                    np.array([[6, 7]], np.int64), np.ones(1), 0.01)
    _pressure(points, 0.03, 10.0, 1.0, None)
    warm_up()
    controller_step.warm_up()
    _kinematics(np.zeros(6), np.zeros(6), np.eye(4), np.eye(4), np.array([6]), np.zeros((1, 3)))
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"[setup] the planner's compiled kernels ready in {compile_kernels():.1f} s")
