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


def _farthest_in_numpy(points, normals, i, line, radius, cone, min_m, max_m):
    """The pairing as the planner did it with a KD-tree: the union of the line's balls, the farthest in both cones."""
    from scipy.spatial import cKDTree
    near = np.unique(np.concatenate([np.asarray(g, int) for g in cKDTree(points).query_ball_point(line, radius)]))
    d = points[near] - points[i]
    distance = np.linalg.norm(d, axis=1)
    u = d / np.maximum(distance, 1e-12)[:, None]
    a1, a2 = -(u @ normals[i]), np.einsum("ij,ij->i", normals[near], u)
    ok = (distance >= min_m) & (distance <= max_m) & (a1 >= cone) & (a2 >= cone)
    if not ok.any():
        return -1, 0.0
    k = np.flatnonzero(ok)[np.argmax(distance[ok])]
    return int(near[k]), float(0.5 * (a1[k] + a2[k]))


def test_a_contacts_farthest_partner_on_the_grid_is_the_kd_trees():
    from handover_drake.grasping.point_grid import farthest_partners
    rng = np.random.default_rng(4)
    # A 6 cm box (flat faces pair across it) and a 3 cm cylinder beside it (its side pairs only across).
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            grid = rng.uniform(-0.03, 0.03, (600, 3))
            grid[:, axis] = 0.03 * sign
            normal = np.zeros((600, 3))
            normal[:, axis] = sign
            faces.append((grid, normal))
    turns = rng.uniform(0, 2 * np.pi, 1500)
    side = np.column_stack([0.1 + 0.015 * np.cos(turns), 0.015 * np.sin(turns), rng.uniform(-0.03, 0.03, 1500)])
    faces.append((side, np.column_stack([np.cos(turns), np.sin(turns), np.zeros(1500)])))
    points = np.vstack([f[0] for f in faces])
    normals = np.vstack([f[1] for f in faces]) + rng.normal(0.0, 0.05, (len(points), 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    firsts = rng.choice(len(points), 300, replace=False)
    steps = np.arange(0.004, 0.081, 0.003)
    lines = points[firsts][:, None, :] - steps[None, :, None] * normals[firsts][:, None, :]
    cone = np.cos(np.arctan(0.8))
    partners, alignment = farthest_partners(PointGrid(points, 0.012), normals, firsts, lines, 0.003, cone, 0.004, 0.081)
    expected = [_farthest_in_numpy(points, normals, i, line, 0.003, cone, 0.004, 0.081) for i, line in zip(firsts, lines)]
    assert 100 < np.count_nonzero(partners >= 0) < 300             # most first contacts pair, not all
    assert partners.tolist() == [j for j, _ in expected]
    assert np.allclose(alignment, [a for _, a in expected], atol=1e-12)
