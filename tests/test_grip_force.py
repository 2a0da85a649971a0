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
