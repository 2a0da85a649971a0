"""Antipodal grasp candidates: force closure on a box and a cylinder, no collision with the table."""

import numpy as np
import pytest

from handover_drake.grasping.antipodal import MAX_WIDTH_M, collides, gripper_boxes, sample_grasps, seed_indices


def box_cloud(size, centre, spacing=0.004):
    """Points and outward normals on the visible faces (top and sides) of a box on the table."""
    sx, sy, sz = size
    points, normals = [], []
    # Grids offset by half a step: no point sits on an edge with two normals.
    xs, ys, zs = (np.arange(-s / 2 + spacing / 2, s / 2, spacing) for s in (sx, sy, sz))
    for x in xs:
        for y in ys:
            points.append([x, y, sz / 2]); normals.append([0, 0, 1])
    for sign in (-1, 1):
        for y in ys:
            for z in zs:
                points.append([sign * sx / 2, y, z]); normals.append([sign, 0, 0])
        for x in xs:
            for z in zs:
                points.append([x, sign * sy / 2, z]); normals.append([0, sign, 0])
    points = np.array(points) + np.array(centre) + [0, 0, sz / 2]
    return points, np.array(normals, float)


def cylinder_cloud(radius, height, centre, spacing=0.004):
    points, normals = [], []
    for angle in np.arange(0, 2 * np.pi, spacing / radius):
        for z in np.arange(0, height, spacing):
            points.append([radius * np.cos(angle), radius * np.sin(angle), z])
            normals.append([np.cos(angle), np.sin(angle), 0])
    for r in np.arange(0, radius, spacing):
        for angle in np.arange(0, 2 * np.pi, spacing / max(r, spacing)):
            points.append([r * np.cos(angle), r * np.sin(angle), height]); normals.append([0, 0, 1])
    return np.array(points) + centre, np.array(normals, float)


UP = np.array([0.0, 0.0, 1.0])


def force_closure(grasp, points, normals, friction=0.8):
    """Both contacts' normals inside the friction cone of the closing line."""
    p1 = grasp.contact_W
    i = int(np.argmin(np.linalg.norm(points - p1, axis=1)))
    p2_guess = p1 + grasp.baseline_W * (grasp.width_m - 0.004)
    j = int(np.argmin(np.linalg.norm(points - p2_guess, axis=1)))
    cone = np.cos(np.arctan(friction))
    return -(normals[i] @ grasp.baseline_W) >= cone - 1e-6 and normals[j] @ grasp.baseline_W >= cone - 1e-6


@pytest.mark.parametrize("shape", ["box", "cylinder"])
def test_candidates_are_force_closure_and_clear_the_table(shape):
    if shape == "box":
        points, normals = box_cloud((0.05, 0.12, 0.06), [0.4, 0.0, 0.0])
    else:
        points, normals = cylinder_cloud(0.03, 0.1, np.array([0.4, 0.0, 0.0]))
    grasps = sample_grasps(points, normals, points, UP, 0.0, np.random.default_rng(0), samples=80)
    assert len(grasps) >= 10
    for grasp in grasps:
        assert force_closure(grasp, points, normals)
        assert grasp.width_m <= MAX_WIDTH_M
        assert not collides(grasp.X_WG, grasp.width_m, points, UP, 0.0)
        corners = np.vstack([np.array([[x, y, z] for x in b[0] for y in b[1] for z in b[2]])
                             for b in gripper_boxes(grasp.width_m)]) @ grasp.X_WG[:3, :3].T + grasp.X_WG[:3, 3]
        assert corners[:, 2].min() > 0.0                       # nothing below the table top
        assert np.isclose(np.linalg.det(grasp.X_WG[:3, :3]), 1.0)


def test_a_box_wider_than_the_stroke_is_grasped_across_its_narrow_side_only():
    points, normals = box_cloud((0.10, 0.05, 0.05), [0.4, 0.0, 0.0])      # 10 cm > 85 mm along x
    grasps = sample_grasps(points, normals, points, UP, 0.0, np.random.default_rng(1), samples=80)
    assert grasps and all(abs(g.baseline_W[0]) < 0.5 for g in grasps)


def test_a_gripper_inside_the_scene_cloud_collides():
    points, normals = box_cloud((0.05, 0.05, 0.05), [0.4, 0.0, 0.0])
    X = np.eye(4)
    X[:3, 3] = [0.4, 0.0, 0.3]       # far above it, the wrist behind the palm clear of the table too
    assert not collides(X, 0.06, points, UP, 0.0)
    X[:3, 3] = [0.4 + 0.03, 0.0, 0.05]  # a finger through the box's side
    assert collides(X, 0.01, points, UP, 0.0)


def test_first_contacts_come_from_the_region_left_to_the_robot():
    rng = np.random.default_rng(0)
    seeds = np.zeros(1000, bool)
    seeds[:100] = True                                     # a tenth of the object is the robot's
    chosen = seed_indices(1000, rng, 60, seeds)
    assert len(chosen) == 60 + 20 and len(set(chosen)) == 80
    assert np.all(chosen[:60] < 100)                       # all 60 from the region, 20 more from anywhere
    assert len(seed_indices(1000, rng, 60, None)) == 60


def test_a_region_on_one_end_of_a_box_gets_every_grasp_there():
    points, normals = box_cloud((0.03, 0.16, 0.04), [0.4, 0.0, 0.0])
    seeds = points[:, 1] > 0.05                            # the last 3 cm of a 16 cm bar
    grasps = sample_grasps(points, normals, points, UP, 0.0, np.random.default_rng(2), samples=30, seeds=seeds)
    near_end = np.mean([g.contact_W[1] > 0.04 for g in grasps])
    unbiased = sample_grasps(points, normals, points, UP, 0.0, np.random.default_rng(2), samples=30)
    assert near_end > 0.6 > np.mean([g.contact_W[1] > 0.04 for g in unbiased])



def test_a_low_bars_grasp_from_above_goes_as_deep_as_the_table_lets_it():
    # A bar 10 mm high: the pads centred on its contacts put the tips through the table, so each grasp
    # slides back along its approach until the tips just clear it (TABLE_CLEARANCE_M), not to the next of a
    # 6 mm grid (which left a scissors' blades in the pads' last 8 mm and they turned out on the lift).
    from handover_drake.grasping.antipodal import (PAD_HALF_DEPTH_M, TABLE_CLEARANCE_M, box_corners,
                                                   table_shifts)
    points, normals = box_cloud((0.02, 0.12, 0.01), [0.4, 0.0, 0.0], spacing=0.002)
    grasps = sample_grasps(points, normals, points, UP, 0.0, np.random.default_rng(3), samples=60)
    above = [g for g in grasps if g.approach_W @ UP < -0.98]
    assert len(above) >= 5
    for g in above:
        lowest = min(float((g.X_WG[:3, :3] @ c + g.X_WG[:3, 3])[2]) for b in gripper_boxes(g.width_m)
                     for c in box_corners(b))
        assert TABLE_CLEARANCE_M <= lowest <= TABLE_CLEARANCE_M + 0.0002
        # ... the finger tips lowest, so the 10 mm bar fills the pads' last 9.5 mm of their 36 mm
        assert abs(g.X_WG[2, 3] - PAD_HALF_DEPTH_M - TABLE_CLEARANCE_M) <= 0.0002
    # A level approach cannot rise off the table by sliding back: no shift helps it.
    level = np.eye(4)[None].copy()
    level[0, :3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]      # approach along +y, closing along x
    level[0, :3, 3] = [0.4, 0.0, 0.005]
    assert np.isinf(table_shifts(level, 0.03, UP, 0.0)[0])


def test_a_neighbours_wall_just_outside_a_finger_blocks_it_and_the_object_inside_does_not():
    # A clamp against a frying pan's wall: the camera sees the wall's rim, not its side below, so the
    # fingers' outer faces are grown 4 mm against the scene; their inner faces, which meet the object, are not.
    from handover_drake.grasping.antipodal import FINGER_OUTSIDE_MARGIN_M, collides_many, grasp_pose
    from handover_drake.grasping.point_grid import PointGrid
    from handover_drake.gripper import FINGER_THICKNESS_M

    assert FINGER_OUTSIDE_MARGIN_M == pytest.approx(0.004)
    X_WG = grasp_pose(np.array([0.5, 0.0, 0.02]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    width = 0.03
    outer = 0.5 + width / 2 + FINGER_THICKNESS_M                       # the right finger's outer face (x)
    ys, zs = np.meshgrid(np.arange(-0.008, 0.009, 0.004), np.arange(0.0, 0.03, 0.004))
    wall = lambda x: PointGrid(np.column_stack([np.full(ys.size, x), ys.ravel(), zs.ravel()]))  # noqa: E731
    hit = lambda scene, **kw: bool(collides_many(X_WG[None], width, scene, None, 0.0, **kw)[0])  # noqa: E731
    assert hit(wall(outer + 0.002)) and not hit(wall(outer + 0.002), outside_m=0.0)
    assert not hit(wall(outer + 0.005))                                  # beyond the margin
    inside = PointGrid(np.column_stack([np.full(ys.size, 0.5 + width / 2 - 0.001), ys.ravel(), zs.ravel()]))
    assert not hit(inside)                                               # 1 mm inside the pad: not grown


def test_a_can_wider_than_the_stroke_is_taken_across_a_chord_at_the_pads_side_edges():
    # A fish can lying flat, 86 mm across: no line through its axis fits the 85 mm stroke, so its side pairs
    # only as chords. Flat pads centred on a chord meet the can's bulge between the contacts; slid along
    # their width until the contacts sit at their side edges, they come down clear of it and close on the
    # contacts alone, the can's whole height in their depth (not its rim at their tips).
    from handover_drake.grasping.antipodal import EDGE_INSET_M, FINGER_HALF_WIDTH_M, edge_pairs
    from handover_drake.grasping.grasp_quality import load_check
    from handover_drake.perception.segmentation import TablePlane

    points, normals = cylinder_cloud(0.043, 0.033, np.array([0.45, 0.0, 0.0]), spacing=0.003)
    grasps = sample_grasps(points, normals, points, UP, 0.0, np.random.default_rng(4), samples=80, chords=True)
    chords = [g for g in grasps if g.edge_tan != 0.0]
    assert len(chords) >= 10
    for g in chords:
        assert g.width_m <= MAX_WIDTH_M and g.approach_W @ UP < -0.99           # from above, across the side
        assert not collides(g.X_WG, g.width_m, points, UP, 0.0)
        local = (g.contact_W - g.X_WG[:3, 3]) @ g.X_WG[:3, :3]
        assert abs(local[1]) == pytest.approx(FINGER_HALF_WIDTH_M - EDGE_INSET_M, abs=1e-6)   # at a side edge
        assert np.sign(local[1]) == -np.sign(g.edge_tan)       # the squeeze pushes toward the contact's side
        assert 0.26 < abs(g.edge_tan) <= np.tan(np.radians(30.0)) + 1e-9   # 15-30 degrees: inside the cone
        load = load_check(g.X_WG, g.width_m, points, TablePlane(UP, 0.0), 0.171 * 9.81, 60.0, 0.8,
                          edge_tan=g.edge_tan)
        assert load.engagement > 0.4 and load.utilisation < 1.0             # its height in the pads
    # Without the chords (the straight pairs alone), only the can's top pairs: nothing across its side.
    straight = [g for g in grasps if g.edge_tan == 0.0]
    assert all(abs(g.baseline_W @ UP) > 0.5 or g.width_m < 0.02 for g in straight)
    # A box's long sides pair as no chord: the tilted lines leave both friction cones before the stroke.
    box, box_normals = box_cloud((0.10, 0.05, 0.05), [0.4, 0.0, 0.0])
    faces = np.flatnonzero(np.abs(box_normals[:, 0]) > 0.9)
    assert edge_pairs(box, box_normals, faces[::5]) == []
