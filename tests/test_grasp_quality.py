"""The grasp-quality measure: what the pads' patches resist against the object's weight, on analytic cases."""

import numpy as np
import pytest

from handover_drake.grasping.antipodal import PAD_HALF_DEPTH_M, grasp_pose
from handover_drake.grasping.grasp_quality import load_check
from handover_drake.perception.segmentation import TablePlane
from test_grip_force import box_cloud      # points on a box's top and sides, resting on the table

TABLE = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)
DOWN = np.array([0.0, 0.0, -1.0])


def sphere_cloud(radius, centre, count=3000):
    golden = np.pi * (3 - np.sqrt(5))
    k = np.arange(count)
    z = 1 - 2 * (k + 0.5) / count
    r = np.sqrt(1 - z ** 2)
    return np.column_stack([r * np.cos(golden * k), r * np.sin(golden * k), z]) * radius + centre


def test_a_bar_pinched_off_its_centre_of_mass_twists_out_of_the_pads():
    # A 30 cm bar, 2 cm square, 4 N, lying along y; taken from above across its width (closing along x).
    bar = box_cloud((0.02, 0.30, 0.02), (0.0, 0.0, 0.0), spacing=0.003)
    checks = {}
    for offset in (0.0, 0.05, 0.12):
        X_WG = grasp_pose(np.array([0.0, offset, 0.02 - PAD_HALF_DEPTH_M + 0.001]), np.array([1.0, 0.0, 0.0]), DOWN)
        checks[offset] = load_check(X_WG, 0.024, bar, TABLE, weight_n=4.0, force_n=20.0, friction=0.8)
    assert checks[0.0].utilisation < 0.3                       # held at its centre: the weight only slides
    assert checks[0.0].slide_twist == pytest.approx(4.0 * (1 + 2.0 / 9.81) / (2 * 0.8 * 20.0), rel=0.05)
    assert checks[0.05].utilisation > 2 * checks[0.0].utilisation
    assert checks[0.12].utilisation > 1.0                      # 12 cm off: its weight turns it out of the pads


def test_a_blade_in_the_pads_middle_engages_more_than_at_their_edge():
    # A vertical plate 3 mm thick and 4 cm tall, taken from above across its thickness.
    plate = box_cloud((0.003, 0.06, 0.04), (0.0, 0.0, 0.0), spacing=0.001)
    closing = np.array([1.0, 0.0, 0.0])
    at_edge = grasp_pose(np.array([0.0, 0.0, 0.04 + PAD_HALF_DEPTH_M - 0.003]), closing, DOWN)   # 3 mm at the tips
    in_middle = grasp_pose(np.array([0.0, 0.0, 0.04 - PAD_HALF_DEPTH_M]), closing, DOWN)          # whole pads
    edge = load_check(at_edge, 0.007, plate, TABLE, weight_n=1.0, force_n=20.0, friction=0.8)
    middle = load_check(in_middle, 0.007, plate, TABLE, weight_n=1.0, force_n=20.0, friction=0.8)
    assert edge.patch_m[0] == pytest.approx(0.003, abs=1e-3)
    assert middle.patch_m[0] == pytest.approx(2 * PAD_HALF_DEPTH_M, abs=1e-3)
    assert edge.engagement < 0.1 < 0.9 < middle.engagement
    # The same sideways pull on both (the plate's centre of mass 5 cm along it): the edge tilts first.
    com = np.array([0.0, 0.05, 0.02])
    edge_load = load_check(at_edge, 0.007, plate, TABLE, 1.0, 20.0, 0.8, com_W=com)
    middle_load = load_check(in_middle, 0.007, plate, TABLE, 1.0, 20.0, 0.8, com_W=com)
    assert edge_load.utilisation > middle_load.utilisation


def test_a_spheres_antipodal_grasp_resists_more_than_a_glancing_one():
    # A 3 cm orange of 2 N held from the side (approach along +y, closing along x): through its centre,
    # or 2.5 cm back along the approach, the pads' tips on it behind its widest part, where its weight
    # twists it about the closing axis.
    centre = np.array([0.0, 0.0, 0.03])
    orange = sphere_cloud(0.03, centre)
    closing, approach = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    through = grasp_pose(centre, closing, approach)
    back = 0.025
    glancing = grasp_pose(centre - back * approach, closing, approach)
    chord = 2 * np.sqrt(0.03 ** 2 - (back - PAD_HALF_DEPTH_M) ** 2) + 0.004
    a = load_check(through, 0.064, orange, TABLE, weight_n=2.0, force_n=20.0, friction=0.8, com_W=centre)
    b = load_check(glancing, chord, orange, TABLE, weight_n=2.0, force_n=20.0, friction=0.8, com_W=centre)
    assert a.slide_twist < 0.2
    assert b.utilisation > 3 * a.utilisation
