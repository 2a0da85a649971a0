"""The station diagram: ports, resting objects, the camera's view of every object."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from handover_drake.images import label_array
from handover_drake.station import LABEL_OBJECT_BASE, build_holding_diagram, build_station

INPUTS = ["ur5e.actuation", "gripper.command", "applied_spatial_force"]
OUTPUTS = ["ur5e.state", "gripper.state", "camera.rgb_image", "camera.depth_image", "camera.label_image",
           "camera.X_WC", "body_poses", "contact_results", "body_spatial_velocities", "plant.state"]


def test_station_exposes_the_architecture_ports(small_scenario):
    station = build_station(small_scenario)
    diagram = station.diagram
    assert [diagram.get_input_port(i).get_name() for i in range(diagram.num_input_ports())] == INPUTS
    assert [diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())] == OUTPUTS + [
        f"{placed.name}.state" for placed in station.objects]
    assert diagram.GetOutputPort(f"{station.objects[0].name}.state").size() == 13
    assert diagram.GetInputPort("ur5e.actuation").size() == 6
    assert diagram.GetOutputPort("ur5e.state").size() == 12
    assert diagram.GetOutputPort("gripper.state").size() == 2


def object_positions(station, context):
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    return np.array([plant.EvalBodyPoseInWorld(plant_context, plant.GetBodyByName(
        "body", plant.GetModelInstanceByName(o.name))).translation() for o in station.objects])


def test_objects_rest_on_the_table_and_the_arm_holds_its_pose(small_scenario):
    diagram, station = build_holding_diagram(small_scenario)
    simulator = Simulator(diagram)
    simulator.Initialize()
    before = object_positions(station, simulator.get_context())
    simulator.AdvanceTo(2.0)
    after = object_positions(station, simulator.get_context())
    drift_mm = 1000 * np.linalg.norm(after - before, axis=1)
    print("drift (mm):", dict(zip([o.class_name for o in station.objects], drift_mm.round(3))))
    assert drift_mm.max() < 1.0
    q = diagram.GetOutputPort("ur5e.state").Eval(simulator.get_context())[:6]
    assert np.abs(q - small_scenario.robot.observation_q).max() < 1e-3


def test_an_object_knocked_off_the_table_comes_to_rest_on_the_floor(small_scenario):
    # Measured: a clamp knocked off the table fell, spinning ever faster, until the simulation hit NaN.
    from pydrake.math import RigidTransform
    diagram, station = build_holding_diagram(small_scenario)
    simulator = Simulator(diagram)
    context = simulator.get_context()
    plant = station.plant
    body = plant.GetBodyByName("body", plant.GetModelInstanceByName(station.objects[0].name))
    plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), body, RigidTransform([0.45, 0.6, 0.05]))
    simulator.Initialize()
    simulator.AdvanceTo(1.5)
    plant_context = plant.GetMyContextFromRoot(context)
    z = plant.EvalBodyPoseInWorld(plant_context, body).translation()[2]
    speed = np.linalg.norm(plant.EvalBodySpatialVelocityInWorld(plant_context, body).get_coeffs())
    assert -0.74 < z < -0.6 and speed < 0.05            # on the floor 73 cm under the table top, still


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_every_placed_object_appears_in_the_label_image(default_scenario, seed):
    scenario = dataclasses.replace(default_scenario, scene=dataclasses.replace(default_scenario.scene, seed=seed))
    diagram, station = build_holding_diagram(scenario)
    context = diagram.CreateDefaultContext()
    labels = label_array(diagram.GetOutputPort("camera.label_image").Eval(context))
    assert labels.shape == (480, 640)
    for obj in station.objects:
        pixels = np.isin(labels, list(obj.part_labels.values())).sum()
        assert pixels > 200, f"{obj.name} covers only {pixels} pixels"
    # Parts are their own geometries: the label image tells them apart.
    visible = {int(v) for v in np.unique(labels) if v >= LABEL_OBJECT_BASE}
    assert len(visible) > len(station.objects)


def test_camera_is_d435_like_and_reports_its_pose(small_scenario):
    diagram, station = build_holding_diagram(small_scenario)
    context = diagram.CreateDefaultContext()
    rgb = diagram.GetOutputPort("camera.rgb_image").Eval(context)
    depth = diagram.GetOutputPort("camera.depth_image").Eval(context).data[:, :, 0]
    assert (rgb.width(), rgb.height()) == (640, 480)
    X_WC = diagram.GetOutputPort("camera.X_WC").Eval(context)
    table_center = np.asarray(small_scenario.table.center_xyz)
    # Looking straight down at the table from about 0.72 m: the centre pixel sees the table top.
    assert X_WC.rotation().col(2) @ [0, 0, -1] > 0.99
    assert depth[240, 320] == pytest.approx(X_WC.translation()[2] - table_center[2], abs=0.01)


def test_the_objects_feet_touch_the_table_but_never_the_gripper(small_scenario):
    # The support spheres sit at the footprint's corners: pads closing on an object's lower edge squeezed
    # them (two point contacts, no torsional friction) and a medium clamp turned 90 degrees on the lift.
    from pydrake.geometry import Role

    station = build_station(small_scenario)
    plant, inspector = station.plant, station.scene_graph.model_inspector()

    def geometries(model, keep):
        ids = []
        for body_index in plant.GetBodyIndices(model):
            frame = plant.GetBodyFrameIdOrThrow(body_index)
            ids += [g for g in inspector.GetGeometries(frame, Role.kProximity) if keep(inspector.GetName(g))]
        return ids

    table = plant.GetModelInstanceByName("table")
    robot = geometries(station.gripper, lambda n: True) + geometries(station.ur5e, lambda n: True)
    for placed in station.objects:
        model = plant.GetModelInstanceByName(placed.name)
        feet = geometries(model, lambda n: n.split("::")[-1].startswith("foot_"))
        body = geometries(model, lambda n: not n.split("::")[-1].startswith("foot_"))
        assert len(feet) >= 3 and body
        assert all(inspector.CollisionFiltered(f, r) for f in feet for r in robot)
        assert not any(inspector.CollisionFiltered(b, r) for b in body for r in robot)
        assert not any(inspector.CollisionFiltered(f, t) for f in feet for t in geometries(table, lambda n: True))


def test_the_wrist_camera_renders_the_same_pictures_on_a_built_station_as_on_one_built_for_them(small_scenario):
    # The demo renders its view on the handover Diagram's own station (its default state is the observation
    # pose) instead of building a second station for it: the same pictures, bit for bit.
    from handover_drake.person.scene_truth import camera_frame, render_view

    alone = camera_frame(small_scenario)
    on_built = camera_frame(small_scenario, build_station(small_scenario))
    for a, b in zip(alone[:4], on_built[:4]):            # rgb, depth, labels, X_WC
        assert np.array_equal(a, b, equal_nan=True)
    assert alone[0].std() > 10 and np.count_nonzero(alone[2] >= LABEL_OBJECT_BASE) > 100   # a real picture
    view = render_view(small_scenario, build_station(small_scenario))
    assert [o.name for o in view.objects] == [o.name for o in render_view(small_scenario).objects]


def test_the_camera_renders_from_a_scene_of_its_own_that_follows_the_bodies(small_scenario):
    # The physics' scene graph keeps no renderer (a step would move the renderer's actors of every geometry);
    # the camera's scene holds a copy of each perception geometry and takes the bodies' poses as it renders.
    from pydrake.geometry import Role

    station = build_station(small_scenario)
    render_scene = station.diagram.GetSubsystemByName("render_scene")
    assert station.scene_graph.RendererCount() == 0 and render_scene.RendererCount() == 1
    physics, camera = station.scene_graph.model_inspector(), render_scene.model_inspector()
    assert camera.NumGeometriesWithRole(Role.kPerception) == physics.NumGeometriesWithRole(Role.kPerception) > 20
    assert camera.NumGeometriesWithRole(Role.kProximity) == 0
    context = station.diagram.CreateDefaultContext()
    plant, plant_context = station.plant, station.plant.GetMyMutableContextFromRoot(context)
    camera_frame = plant.GetFrameByName("camera_frame", station.gripper)
    before = station.diagram.GetOutputPort("camera.depth_image").Eval(context).data.copy()
    q = plant.GetPositions(plant_context, station.ur5e)
    plant.SetPositions(plant_context, station.ur5e, q + [0.2, 0.0, 0.0, 0.0, 0.3, 0.0])
    X_WC = station.diagram.GetOutputPort("camera.X_WC").Eval(context)
    X_WC_plant = plant.CalcRelativeTransform(plant_context, plant.world_frame(), camera_frame)
    assert np.allclose(X_WC.GetAsMatrix4(), X_WC_plant.GetAsMatrix4(), atol=1e-12)
    after = station.diagram.GetOutputPort("camera.depth_image").Eval(context).data
    seen = np.isfinite(before) & np.isfinite(after)
    moved = np.count_nonzero(np.abs(before[seen] - after[seen]) > 0.01) / before.size
    assert moved > 0.05                             # the picture turned with the arm
