"""The grip force: the pads' pressure on the contact patch bounded, a thin edge squeezed gently."""

import numpy as np
import pytest

from handover_drake.grasping.antipodal import PAD_HALF_DEPTH_M, grasp_pose
from handover_drake.grasping.grip_force import (
    MAX_PAD_PRESSURE_PA,
    MIN_GRIP_FORCE_N,
    contact_patch,
    grip_force,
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


def test_scissors_thick_handles_are_not_an_edge():
    # 7 mm tall, seen from above, pads' lower edge 1 mm above the table: 6 mm of contact.
    points = box_cloud((0.012, 0.05, 0.007), (0.0, 0.0, 0.0), spacing=0.002)
    top = points[points[:, 2] > 0.0069]
    assert contact_patch(top_down_grasp(), 0.016, top, TABLE)[0] == pytest.approx(0.006, abs=3e-4)
    assert grip_force(top_down_grasp(), 0.016, top, TABLE) is None


def test_nothing_between_the_pads_gets_the_floor():
    points = box_cloud((0.02, 0.02, 0.02), (0.3, 0.0, 0.0))
    assert grip_force(top_down_grasp(), 0.03, points, TABLE) == MIN_GRIP_FORCE_N
    assert grip_force(top_down_grasp(), 0.03, points, None) == MIN_GRIP_FORCE_N
