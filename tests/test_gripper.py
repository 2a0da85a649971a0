"""The parallel gripper: commanded widths, symmetric fingers, force-limited squeeze."""

import dataclasses

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from handover_drake.gripper import GRASP_FRAME_IN_TOOL0_M, PAD_HALF_DEPTH_M
from handover_drake.station import (
    add_gripper,
    add_gripper_interface,
    add_joint_hold,
    build_station,
    configure_gripper_actuator,
    full_squeeze_command_m,
    make_parser,
)

BLOCK_SDF = """<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu"><model name="block"><link name="block">
  <collision name="c"><geometry><box><size>{w} 0.03 0.05</size></box></geometry>
    <drake:proximity_properties><drake:compliant_hydroelastic/>
      <drake:hydroelastic_modulus>5e6</drake:hydroelastic_modulus>
      <drake:mu_dynamic>0.8</drake:mu_dynamic></drake:proximity_properties></collision>
</link></model></sdf>"""


def test_gripper_reaches_commanded_widths(small_scenario):
    builder = DiagramBuilder()
    station = build_station(small_scenario)
    builder.AddSystem(station.diagram)
    add_joint_hold(builder, station, small_scenario.robot.observation_q)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = station.diagram.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    reached = []
    for k, width in enumerate([0.02, 0.06, 0.0, 0.085]):
        station.diagram.GetInputPort("gripper.command").FixValue(context, [width])
        simulator.AdvanceTo(0.6 * (k + 1))
        measured, rate = station.diagram.GetOutputPort("gripper.state").Eval(context)
        q = station.plant.GetPositions(station.plant.GetMyContextFromRoot(simulator.get_context()), station.gripper)
        reached.append((width, measured, q[0] - q[1], rate))
    for width, measured, asymmetry, rate in reached:
        assert measured == pytest.approx(width, abs=1e-3)
        assert abs(asymmetry) < 1e-4           # the coupler keeps the fingers symmetric
        assert abs(rate) < 1e-2


def _gripper_rig(scenario, object_sdf: str, weld_at_z: float | None = None):
    """(diagram, plant, simulator): the gripper alone at z = 0.5 m pointing up, no gravity, open round an
    object (`object_sdf`, welded at `weld_at_z` or free); the diagram's input `command` is the opening (as
    the station clips it), its output `width` the measured one."""
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=scenario.plant.time_step_s, discrete_contact_approximation="lagged",
                                  stiction_tolerance=scenario.plant.stiction_tolerance_m_s)
    plant, _ = AddMultibodyPlant(config, builder)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    gripper = add_gripper(plant, plant.world_frame(), RigidTransform([0.0, 0.0, 0.5]))
    configure_gripper_actuator(plant, gripper, scenario)
    model = make_parser(plant).AddModelsFromString(object_sdf, "sdf")[0]
    if weld_at_z is not None:
        body = plant.get_body(plant.GetBodyIndices(model)[0])
        plant.WeldFrames(plant.world_frame(), body.body_frame(), RigidTransform([0.0, 0.0, weld_at_z]))
    plant.Finalize()
    command, width = add_gripper_interface(builder, plant, gripper, full_squeeze_command_m(scenario.gripper))
    builder.ExportInput(command.get_input_port(), "command")
    builder.ExportOutput(width.get_output_port(), "width")
    diagram = builder.Build()
    return diagram, plant, Simulator(diagram)


def _gripper_round_a_block(scenario, block_m: float = 0.04):
    """`_gripper_rig` round a welded block `block_m` across, between the pads."""
    return _gripper_rig(scenario, BLOCK_SDF.format(w=block_m), weld_at_z=0.635)


def _pad_forces(plant, context) -> list[float]:
    """The magnitude of each hydroelastic contact force (one per pad on the block)."""
    contacts = plant.get_contact_results_output_port().Eval(plant.GetMyContextFromRoot(context))
    return [np.linalg.norm(contacts.hydroelastic_contact_info(i).F_Ac_W().translational())
            for i in range(contacts.num_hydroelastic_contacts())]


@pytest.mark.parametrize("force_limit_n", [20.0, 60.0])
def test_gripper_squeezes_with_its_force_limit(default_scenario, force_limit_n):
    scenario = dataclasses.replace(default_scenario, gripper=dataclasses.replace(
        default_scenario.gripper, force_limit_n=force_limit_n))
    diagram, plant, simulator = _gripper_round_a_block(scenario)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("command").FixValue(context, [0.0])
    simulator.AdvanceTo(1.5)
    forces = _pad_forces(plant, context)
    assert len(forces) == 2                          # both pads touch the block
    assert forces == pytest.approx([force_limit_n, force_limit_n], rel=0.05)
    assert diagram.GetOutputPort("width").Eval(context)[0] == pytest.approx(0.04, abs=1.5e-3)


@pytest.mark.parametrize("block_m", [0.006, 0.011])
def test_a_narrow_object_is_squeezed_with_the_full_force(default_scenario, block_m):
    # Commanded to 0 the PD pushed with kp width / 4 below 4 F / kp (12 mm): scissors 8 mm across got
    # 40 N and small clamps' jaws lost their squeeze as the pads sank in. A 2F-85 applies its force
    # setting at any opening: the full-squeeze command does.
    diagram, plant, simulator = _gripper_round_a_block(default_scenario, block_m)
    context = simulator.get_mutable_context()
    diagram.GetInputPort("command").FixValue(context, [full_squeeze_command_m(default_scenario.gripper)])
    simulator.AdvanceTo(1.5)
    forces = _pad_forces(plant, context)
    assert len(forces) == 2
    assert forces == pytest.approx([60.0, 60.0], rel=0.05)


def _squeeze_with_the_supervisor(scenario, diagram, simulator, grip_force_n, steps: int, then=None) -> list[float]:
    """The supervisor's width command for a grasp squeezing with `grip_force_n`, refreshed every 10 ms from
    the measured opening for `steps` steps (`then(k)` before step k); the commands sent."""
    from handover_drake.messages import Grasp
    from handover_drake.supervision import HandoverSequence, SupervisorConfig, SupervisorState

    context = simulator.get_mutable_context()
    core = HandoverSequence(np.eye(4), np.zeros(6), SupervisorConfig(
        finger_kp_n_per_m=scenario.gripper.kp_n_per_m, grip_force_limit_n=scenario.gripper.force_limit_n))
    grasp = Grasp(np.eye(4), 0.03, np.zeros(3), np.zeros(3), np.zeros(3), 1.0, grip_force_n=grip_force_n)
    state = SupervisorState(phase="grasp", width_command_m=core.full_squeeze_m(), planned=(grasp,))
    commands = []
    for k in range(steps):
        if then is not None:
            then(k)
        measured = float(diagram.GetOutputPort("width").Eval(context)[0])
        commands.append(core.gripper_command(dataclasses.replace(state, width_m=measured)))
        diagram.GetInputPort("command").FixValue(context, [commands[-1]])
        simulator.AdvanceTo(0.01 * (k + 1))
    return commands


def _block_squeezed_by_the_supervisor(scenario, grip_force_n):
    """A 40 mm block between the pads; the supervisor's width command, refreshed every 10 ms, closes on it."""
    diagram, plant, simulator = _gripper_round_a_block(scenario)
    commands = _squeeze_with_the_supervisor(scenario, diagram, simulator, grip_force_n, 150)
    context = simulator.get_context()
    forces = _pad_forces(plant, context)
    return forces, commands, float(diagram.GetOutputPort("width").Eval(context)[0])


@pytest.mark.parametrize("grip_force_n, expected_n", [(15.0, 15.0), (None, 60.0), (500.0, 60.0)])
def test_the_supervisor_squeezes_with_the_grasps_force(default_scenario, grip_force_n, expected_n):
    forces, commands, width = _block_squeezed_by_the_supervisor(default_scenario, grip_force_n)
    assert len(forces) == 2
    assert forces == pytest.approx([expected_n, expected_n], rel=0.1)
    assert width == pytest.approx(0.04, abs=1.5e-3)          # closed on the block either way
    if expected_n < 60.0:
        assert commands[0] > 0.0 and min(commands) >= 0.0     # a staircase, not a jump to zero


def test_the_gripper_module_has_the_models_stroke_and_pads():
    # One home for the gripper's numbers (`handover_drake/gripper.py`); they are the SDF's.
    import xml.etree.ElementTree as ET

    from handover_drake import gripper
    from handover_drake.station import GRIPPER_SDF

    model = ET.parse(GRIPPER_SDF).getroot().find("model")
    joint = model.find("joint[@name='left_finger_joint']")
    assert 2 * float(joint.find("axis/limit/upper").text) == pytest.approx(gripper.STROKE_M)
    pad = model.find("link[@name='left_finger']/visual[@name='pad']")
    x, _, z = (float(v) for v in pad.find("pose").text.split()[:3])
    size = [float(v) for v in pad.find("geometry/box/size").text.split()]
    assert z == pytest.approx(gripper.GRASP_FRAME_IN_TOOL0_M)
    assert size[1] / 2 == pytest.approx(gripper.FINGER_HALF_WIDTH_M)
    assert size[2] / 2 == pytest.approx(gripper.PAD_HALF_DEPTH_M)
    finger = model.find("link[@name='left_finger']/collision[@name='finger']")
    thickness = float(finger.find("geometry/box/size").text.split()[0])
    assert size[0] + thickness == pytest.approx(gripper.FINGER_THICKNESS_M)
    # The compliant pad reaches past the tip by its half thickness; the rigid finger to the tip itself.
    field = model.find("link[@name='left_finger']/collision[@name='pad']")
    field_z = float(field.find("pose").text.split()[2])
    field_depth = float(field.find("geometry/box/size").text.split()[2])
    assert field_z + field_depth / 2 == pytest.approx(z + gripper.PAD_HALF_DEPTH_M + gripper.PAD_FIELD_PAST_TIP_M)
    assert field_z - field_depth / 2 == pytest.approx(z - gripper.PAD_HALF_DEPTH_M)
    assert gripper.PAD_FIELD_PAST_TIP_M == pytest.approx(size[0] / 2)
    finger_z = float(finger.find("pose").text.split()[2])
    finger_depth = float(finger.find("geometry/box/size").text.split()[2])
    assert finger_z + finger_depth / 2 == pytest.approx(z + gripper.PAD_HALF_DEPTH_M)


def _weighed_after_the_squeeze(scenario, object_sdf: str, body_name: str, z0: float, grip_force_n: float):
    """The object's pose after `_gripper_rig` squeezes it with the supervisor's command for `grip_force_n` (its
    centre started `z0` up, between the pads) for 1 s, then 3 s of its weight pulling toward the pads' tips (an
    object taken from above and lifted)."""
    diagram, plant, simulator = _gripper_rig(scenario, object_sdf)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    body = plant.GetBodyByName(body_name)
    plant.SetFreeBodyPose(plant_context, body, RigidTransform([0.0, 0.0, z0]))

    def weigh_after_the_squeeze(k):                   # squeezed and settled: now its weight
        if k == 100:
            plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 9.81])
    _squeeze_with_the_supervisor(scenario, diagram, simulator, grip_force_n, 400, weigh_after_the_squeeze)
    return plant.EvalBodyPoseInWorld(plant_context, body)


PLATE_SDF = """<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu"><model name="plate"><link name="plate">
  <inertial><pose>0 {com_y} 0 0 0 0</pose><mass>{mass}</mass>
    <inertia><ixx>2e-4</ixx><iyy>1e-5</iyy><izz>2e-4</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
  <collision name="c"><geometry><box><size>0.02 0.06 0.003</size></box></geometry>
    <drake:proximity_properties><drake:compliant_hydroelastic/>
      <drake:hydroelastic_modulus>5e7</drake:hydroelastic_modulus>
      <drake:mu_dynamic>0.8</drake:mu_dynamic></drake:proximity_properties></collision>
</link></model></sdf>"""


def _plate_slid_in_the_tips(scenario, inside_m: float, grip_force_n: float, mass_kg: float, com_y_m: float) -> float:
    """How far (m) a 3 mm plate, its centre `inside_m` inside the pads' tips and its centre of mass `com_y_m` along
    the pads' width, slides in 3 s once gravity pulls it toward the tips (a blade lying flat, taken from above and
    lifted), squeezed with the supervisor's command for `grip_force_n`."""
    z0 = 0.5 + GRASP_FRAME_IN_TOOL0_M + PAD_HALF_DEPTH_M - inside_m
    X = _weighed_after_the_squeeze(scenario, PLATE_SDF.format(mass=mass_kg, com_y=com_y_m), "plate", z0, grip_force_n)
    return float(X.translation()[2] - z0)


@pytest.mark.parametrize("inside_m, grip_force_n, mass_kg, com_y_m", [
    (0.0005, 60.0, 0.03, 0.07),    # a knife's blade at the full squeeze: shot out of the tips (94 mm in 1 s)
    (0.0015, 15.0, 0.15, 0.07),    # a heavier blade at the pressure bound's squeeze: slid out within 2 s
    (0.0015, 60.0, 0.10, 0.07),    # crept, then fell out at 4 s
])
def test_a_plate_pinched_in_the_pads_tips_stays_in_them(default_scenario, inside_m, grip_force_n, mass_kg, com_y_m):
    # A compliant box's pressure field falls to zero toward its tip face, so in its last 3 mm the contact
    # pushed a thin edge out along the approach (e2e: knives and spatulas lying flat dropped in transport).
    # The pads' compliant boxes now reach past their tips (the SDF): the edge is pressed across the pad.
    assert abs(_plate_slid_in_the_tips(default_scenario, inside_m, grip_force_n, mass_kg, com_y_m)) < 0.0005


ROUND_SDF = """<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu"><model name="round"><link name="round">
  <inertial><pose>0 0.07 0 0 0 0</pose><mass>{mass}</mass>
    <inertia><ixx>2e-4</ixx><iyy>1e-4</iyy><izz>2e-4</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
  <collision name="c"><geometry><mesh><drake:declare_convex/><uri>file://{mesh}</uri></mesh></geometry>
    <drake:proximity_properties><drake:compliant_hydroelastic/>
      <drake:hydroelastic_modulus>5e7</drake:hydroelastic_modulus>
      <drake:hunt_crossley_dissipation>5.0</drake:hunt_crossley_dissipation>
      <drake:mu_dynamic>0.8</drake:mu_dynamic><drake:mu_static>0.8</drake:mu_static></drake:proximity_properties></collision>
</link></model></sdf>"""


def _turned_in_the_pads_deg(scenario, mesh_path, mass_kg: float) -> float:
    """How far (degrees) a round object (a convex mesh, as the catalog's), squeezed at 60 N in the pads' middle,
    turns about the closing axis in 3 s once its weight pulls toward the tips 7 cm along the pads' width."""
    from pydrake.math import RollPitchYaw

    X = _weighed_after_the_squeeze(scenario, ROUND_SDF.format(mass=mass_kg, mesh=mesh_path), "round",
                                   0.5 + GRASP_FRAME_IN_TOOL0_M, 60.0)
    return float(np.degrees(abs(RollPitchYaw(X.rotation()).vector()[0])))


@pytest.mark.parametrize("shape, held_kg, turned_kg", [
    ("bar", 0.8, 1.0),     # 2 cm across the pads' width: pressed on an 11 mm strip
    ("ball", 0.45, 0.8),   # 3 cm: pressed on a disc 15 mm across; the patch the pads would cover within 4 mm of
                           # their faces (the check before) said 0.73 for 0.8 kg, which turned 55 degrees
])
def test_the_load_checks_twist_limit_is_the_simulators(default_scenario, tmp_path, shape, held_kg, turned_kg):
    # The planner's load check (`grasp_quality.pad_pressure`) against the simulated pads, the weight 7 cm off
    # the grasp: where the check says it holds it stays; where it says it turns it does. Held at 80-95 % of
    # the limit it stays, too: with Drake's default stiction tolerance (1e-4 m/s) the bar crept 4.6 degrees in
    # 3 s and the ball 3.0 (`plant.stiction_tolerance_m_s`).
    import trimesh

    from test_grasp_quality import cylinder_cloud, rig_load, sphere_cloud

    mesh = tmp_path / f"{shape}.obj"
    if shape == "bar":
        cloud, width = cylinder_cloud(0.02, 0.08), 0.044
        solid = trimesh.creation.cylinder(radius=0.02, height=0.08, sections=48)
        solid.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))   # its axis along y
    else:
        cloud, width = sphere_cloud(0.03, np.zeros(3)), 0.064
        solid = trimesh.creation.icosphere(subdivisions=4, radius=0.03)
    solid.export(mesh)
    assert rig_load(cloud, width, held_kg).utilisation < 1.0 < rig_load(cloud, width, turned_kg).utilisation
    assert _turned_in_the_pads_deg(default_scenario, mesh, held_kg) < 3.0
    assert _turned_in_the_pads_deg(default_scenario, mesh, turned_kg) > 20.0
