"""The grasp-quality measure: what the pads' patches resist against the object's weight, on analytic cases."""

import numpy as np
import pytest

from handover_drake.grasping.antipodal import PAD_HALF_DEPTH_M, grasp_pose
from handover_drake.grasping.grasp_quality import load_check, pad_pressure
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


def cylinder_cloud(radius, length, spacing=0.002):
    """Points on a cylinder's side, its axis along y through the origin."""
    turns, along = np.meshgrid(np.arange(0, 2 * np.pi, spacing / radius), np.arange(-length / 2, length / 2, spacing))
    return np.column_stack([radius * np.cos(turns.ravel()), along.ravel(), radius * np.sin(turns.ravel())])


# The gripper rig (`test_gripper.test_the_load_checks_twist_limit_is_the_simulators`): 60 N on each pad, the
# object's weight 7 cm along the pads' width from the grasp, pulling toward the tips.
RIG_X_WG = np.eye(4)
RIG_GRAVITY = np.array([0.0, 0.0, 1.0])


def rig_load(cloud, width_m, mass_kg):
    return load_check(RIG_X_WG, width_m, cloud, None, mass_kg * 9.81, 60.0, 0.8, com_W=np.array([0.0, 0.07, 0.0]),
                      lift_accel_m_s2=0.0, gravity_W=RIG_GRAVITY)


def test_the_pads_press_a_round_object_where_it_reaches_them_first():
    # The pads sink in where the object reaches them first: a flat face fills them; a 2 cm bar across them is
    # pressed on a strip about 11 mm wide and a 3 cm ball on a disc 15 mm across (the simulator's contact
    # surfaces: 241 and 218 mm2, the objects' own give included), so their friction's lever against a twist
    # is shorter; the ball's about half of what the patch within 4 mm of the pads' faces gave.
    block = box_cloud((0.03, 0.06, 0.03), (0.0, 0.0, -0.015), spacing=0.002)
    bar, ball = cylinder_cloud(0.02, 0.08), sphere_cloud(0.03, np.zeros(3))
    face = pad_pressure(RIG_X_WG, 0.034, block, 60.0, 1.0)
    strip, disc = pad_pressure(RIG_X_WG, 0.044, bar, 60.0, 1.0), pad_pressure(RIG_X_WG, 0.064, ball, 60.0, -1.0)
    assert face.area_m2 == pytest.approx(0.022 * 0.030, rel=0.05)
    assert strip.area_m2 == pytest.approx(216e-6, rel=0.15) and disc.area_m2 == pytest.approx(np.pi * 0.0075 ** 2, rel=0.15)
    assert face.centre_m == pytest.approx((0.0, 0.0), abs=0.0015) and disc.centre_m == pytest.approx((0.0, 0.0), abs=5e-4)
    assert disc.torsion_m < strip.torsion_m < 0.7 * face.torsion_m
    assert disc.torsion_m == pytest.approx(8 / 15 * 0.0075, rel=0.1)   # a paraboloid over a disc: 8/15 of its radius
    # Twice the pads' squeeze presses a wider disc: more lever.
    assert pad_pressure(RIG_X_WG, 0.064, ball, 120.0, -1.0).torsion_m > 1.15 * disc.torsion_m
    # 1 kg 7 cm off (0.69 N m) turns the bar out of the pads and not the block (the simulator: 28 and 1.8
    # degrees in 3 s).
    assert rig_load(bar, 0.044, 1.0).utilisation > 1.0 > rig_load(block, 0.034, 1.0).utilisation


def test_a_pad_on_nothing_presses_nothing():
    ball = sphere_cloud(0.03, np.zeros(3))
    X_WG = RIG_X_WG.copy()
    X_WG[:3, 3] = [0.0, 0.05, 0.0]                 # the pads' faces beside the ball
    assert pad_pressure(X_WG, 0.064, ball, 60.0, 1.0) is None
    assert rig_load(ball[ball[:, 0] < 0.0], 0.064, 0.1).utilisation == np.inf     # one pad's side only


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


def test_the_compiled_pad_pressure_is_the_numpy_one():
    # Every candidate's two pads are pressed in at planning time by the compiled `_pressure`; the numpy
    # `_pressure_numpy` is its reference: the same centres, levers and areas to 1e-12 on a bar, a ball, a
    # flat face, the table's reach and a pad on nothing.
    from handover_drake.grasping.grasp_quality import _on_the_pads, _pressure, _pressure_numpy
    rng = np.random.default_rng(2)
    ball = rng.normal(size=(3000, 3))
    ball = 0.015 * ball / np.linalg.norm(ball, axis=1)[:, None]
    y, z = np.meshgrid(np.arange(-0.02, 0.02, 0.002), np.arange(-0.03, 0.03, 0.002))
    face = np.column_stack([np.full(y.size, 0.012), y.ravel(), z.ravel()])
    checked = 0
    for cloud in (cylinder_cloud(0.01, 0.08), ball, np.vstack([face, face * [-1, 1, 1]]), ball + [0.0, 0.0, 0.2]):
        local = _on_the_pads(np.eye(4), cloud + rng.normal(0.0, 2e-4, cloud.shape))
        for width, force, sign, reach in ((0.024, 40.0, 1.0, None), (0.034, 60.0, -1.0, 0.01), (0.03, 5.0, 1.0, 0.0)):
            a, b = _pressure_numpy(local, width, force, sign, reach), _pressure(local, width, force, sign, reach)
            assert (a is None) == (b is None)
            if a is not None:
                checked += 1
                assert np.allclose([*a.centre_m, a.torsion_m, a.area_m2], [*b.centre_m, b.torsion_m, b.area_m2],
                                   rtol=1e-12, atol=1e-15)
    assert checked >= 6


def test_a_chord_steeper_than_the_friction_cone_is_squeezed_out_of_the_pads():
    # A chord held at the pads' side edges: the contacts' normals lean `a` off the closing axis, so each pad's
    # squeeze pushes the object sideways by F sin a against the friction mu F cos a. With mu 0.8 a chord at 19
    # degrees (a fish can's, 80 mm across 86) holds with room for the load; one at 42 degrees (tan 0.9 > 0.8)
    # slides out whatever it weighs; a centred grasp (0) is as before.
    block = box_cloud((0.03, 0.06, 0.03), (0.0, 0.0, -0.015), spacing=0.002)
    light = lambda tan: load_check(RIG_X_WG, 0.034, block, None, 0.01, 60.0, 0.8, com_W=np.zeros(3),  # noqa: E731
                                   lift_accel_m_s2=0.0, gravity_W=RIG_GRAVITY, edge_tan=tan)
    assert light(0.0).slide_twist < 0.01
    assert light(np.tan(np.radians(19.0))).slide_twist == pytest.approx(np.tan(np.radians(19.0)) / 0.8, rel=0.02)
    assert light(0.9).slide_twist > 1.0 > light(0.75).slide_twist
    assert light(-0.9).slide_twist == pytest.approx(light(0.9).slide_twist, rel=1e-6)   # either side
