"""The compiled box count on the scene's grid against counting every point in numpy."""

import numpy as np

from handover_drake.grasping.antipodal import _gripper_geometry, grasp_poses
from handover_drake.grasping.point_grid import PointGrid, boxes_hit


def _counted_in_numpy(points, R, p, lows, highs, max_points):
    local = np.einsum("nmj,nji->nmi", points[None] - p[:, None], R)           # (N, M, 3) in each pose's frame
    inside = np.all((local[:, :, None] >= lows) & (local[:, :, None] <= highs), axis=3)
    return np.any(inside.sum(axis=1) > max_points, axis=1)


def test_the_grids_box_count_is_every_points_count():
    rng = np.random.default_rng(3)
    # A scene like a frame's: an object's surface on a 5 mm grid and a few scattered neighbours.
    theta, z = np.meshgrid(np.linspace(0, 2 * np.pi, 60), np.arange(0.0, 0.12, 0.005))
    can = np.column_stack([0.5 + 0.035 * np.cos(theta).ravel(), 0.035 * np.sin(theta).ravel(), z.ravel()])
    points = np.vstack([can, rng.uniform([0.3, -0.2, 0.0], [0.7, 0.2, 0.1], (150, 3))])
    grid = PointGrid(points)
    _, lows, highs = _gripper_geometry(60)
    centres = np.array([0.5, 0.0, 0.06]) + rng.normal(0.0, 0.08, (400, 3))
    approaches = rng.normal(size=(400, 3))
    approaches /= np.linalg.norm(approaches, axis=1)[:, None]
    X = np.concatenate([grasp_poses(centres[k:k + 1], np.cross(approaches[k], [0.0, 0.0, 1.0]) + 1e-9,
                                    approaches[k:k + 1]) for k in range(400)])
    R, p = X[:, :3, :3], X[:, :3, 3]
    for max_points in (0, 2, 10):
        expected = _counted_in_numpy(points, R, p, lows, highs, max_points)
        assert 50 < expected.sum() < 350                       # both outcomes well represented
        assert np.array_equal(boxes_hit(grid, R, p, lows, highs, max_points), expected)


def test_an_empty_grid_holds_nothing():
    grid = PointGrid(np.zeros((0, 3)))
    _, lows, highs = _gripper_geometry(40)
    assert not boxes_hit(grid, np.eye(3)[None], np.zeros((1, 3)), lows, highs, 0).any()
