"""The grip force: the pads' pressure on the contact patch bounded, a thin edge squeezed gently."""

import numpy as np
import pytest

from handover_drake.grasping.antipodal import PAD_HALF_DEPTH_M, grasp_pose
from handover_drake.grasping.grip_force import (
    MAX_PAD_PRESSURE_PA,
    MIN_GRIP_FORCE_N,
    contact_patch,
    grip_force,
    plate_thickness,
    torsion_radius,
    twist_ratio,
)
from handover_drake.perception.segmentation import TablePlane


def box_cloud(size, centre, spacing=0.004):
    """Points on the top and the four sides of a box resting on the table at `centre`."""
    sx, sy, sz = size
    xs, ys, zs = (np.arange(-s / 2 + spacing / 2, s / 2, spacing) for s in (sx, sy, sz))
    top = [[x, y, sz] for x in xs for y in ys]
    sides = [[sign * sx / 2, y, z + sz / 2] for sign in (-1, 1) for y in ys for z in zs]
    sides += [[x, sign * sy / 2, z + sz / 2] for sign in (-1, 1) for x in xs for z in zs]
    return np.array(top + sides) + np.asarray(centre)


TABLE = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)
DOWN = np.array([0.0, 0.0, -1.0])


def top_down_grasp(pad_bottom_m: float = 0.001) -> np.ndarray:
    """Closing along x across a box on the table, the pads' lower edge `pad_bottom_m` above the table."""
    centre = np.array([0.0, 0.0, pad_bottom_m + PAD_HALF_DEPTH_M])
    return grasp_pose(centre, np.array([1.0, 0.0, 0.0]), DOWN)


def test_a_blade_lying_flat_is_squeezed_with_its_strips_worth():
    # A knife blade: 3 mm high, 22 mm across, seen from above (its top face only).
    points = box_cloud((0.022, 0.06, 0.003), (0.0, 0.0, 0.0), spacing=0.002)
    top = points[points[:, 2] > 0.0029]
    X_WG = top_down_grasp()
    height, length = contact_patch(X_WG, 0.026, top, TABLE)
    assert height == pytest.approx(0.002, abs=3e-4)      # the table is the blade's far side: 3 mm - 1 mm
    assert length == pytest.approx(0.022, abs=2.5e-3)    # the pads' whole width
    force = grip_force(X_WG, 0.026, top, TABLE)
    assert force == pytest.approx(MAX_PAD_PRESSURE_PA * height * length, rel=1e-6)
    assert MIN_GRIP_FORCE_N <= force < 15.0


def test_a_tall_box_gets_the_whole_pad_and_the_grippers_force():
    points = box_cloud((0.04, 0.05, 0.08), (0.0, 0.0, 0.0))
    X_WG = grasp_pose(np.array([0.0, 0.0, 0.04]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    height, _ = contact_patch(X_WG, 0.044, points, TABLE)
    assert height == pytest.approx(2 * PAD_HALF_DEPTH_M, abs=1e-9)
    assert grip_force(X_WG, 0.044, points, TABLE) is None          # the gripper's own limit


@pytest.mark.parametrize("pad_bottom_m, contact_m", [(0.001, 0.007), (0.006, 0.002)])
def test_scissors_8_mm_high_are_no_plate_however_little_the_pads_cover(pad_bottom_m, contact_m):
    points = box_cloud((0.012, 0.05, 0.008), (0.0, 0.0, 0.0), spacing=0.002)
    top = points[points[:, 2] > 0.0079]
    X_WG = top_down_grasp(pad_bottom_m)
    assert contact_patch(X_WG, 0.016, top, TABLE)[0] == pytest.approx(contact_m, abs=3e-4)
    assert plate_thickness(X_WG, 0.016, top, TABLE) == pytest.approx(0.008, abs=1e-4)
    assert grip_force(X_WG, 0.016, top, TABLE) is None


def test_from_the_side_or_without_a_table_it_is_the_grippers_force():
    points = box_cloud((0.022, 0.06, 0.003), (0.0, 0.0, 0.0), spacing=0.002)
    side = grasp_pose(np.array([0.0, 0.0, 0.0015]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    assert grip_force(side, 0.026, points, TABLE) is None
    assert grip_force(top_down_grasp(), 0.026, points, None) is None


def test_a_patchs_torsion_radius_is_its_mean_distance_from_the_centre():
    fine = (np.arange(400) + 0.5) / 400 - 0.5
    for height, length in ((0.036, 0.022), (0.002, 0.022), (0.01, 0.01)):
        u, v = np.meshgrid(fine * height, fine * length)
        assert torsion_radius(height, length) == pytest.approx(float(np.mean(np.hypot(u, v))), rel=0.03)


def test_a_bar_held_off_its_centre_twists_with_its_weight_times_the_lever():
    # A 20 x 3 x 4 cm bar on the table taken from above across its 3 cm, the pads' whole 36 x 22 mm on it:
    # gravity twists it about the closing axis by its weight times the grasp's distance along the bar.
    points = box_cloud((0.03, 0.2, 0.04), (0.0, 0.0, 0.0))
    centroid = points.mean(axis=0)
    ratios = []
    for offset in (0.0, 0.04, 0.08):
        X_WG = grasp_pose(np.array([0.0, centroid[1] + offset, 0.001 + PAD_HALF_DEPTH_M]), np.array([1.0, 0.0, 0.0]),
                          DOWN)
        ratios.append(twist_ratio(X_WG, 0.034, points, TABLE, weight_n=15.0, force_n=60.0, friction=0.8))
    height, length = contact_patch(X_WG, 0.034, points, TABLE)          # the pads' 36 mm x the points' 20 mm
    assert height == pytest.approx(2 * PAD_HALF_DEPTH_M) and length == pytest.approx(0.02, abs=1e-3)
    resisted = 2 * 0.8 * 60.0 * torsion_radius(height, length)
    assert ratios[0] == pytest.approx(0.0, abs=1e-9)
    assert ratios[1] == pytest.approx(15.0 * 0.04 / resisted, rel=0.02)
    assert ratios[2] == pytest.approx(2 * ratios[1], rel=0.02)
    assert ratios[2] > 1.0 > ratios[1]                 # 1.5 kg at 8 cm turns out of 60 N pads; at 4 cm it holds
    held_harder = grasp_pose(np.array([0.0, centroid[1] + 0.08, 0.001 + PAD_HALF_DEPTH_M]), np.array([1.0, 0.0, 0.0]),
                             DOWN)
    assert twist_ratio(held_harder, 0.034, points, TABLE, 15.0, 120.0, 0.8) == pytest.approx(ratios[2] / 2, rel=1e-6)


def test_an_object_hanging_straight_below_the_pads_is_not_twisted():
    # A tall box taken from above at its top: its weight hangs along the approach, no lever about the
    # closing axis.
    points = box_cloud((0.04, 0.05, 0.12), (0.0, 0.0, 0.0))
    X_WG = grasp_pose(np.array([0.0, 0.0, 0.11]), np.array([1.0, 0.0, 0.0]), DOWN)
    assert twist_ratio(X_WG, 0.044, points, TABLE, 9.0, 60.0, 0.8) == pytest.approx(0.0, abs=0.01)
