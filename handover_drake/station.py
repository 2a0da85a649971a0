"""The station: plant, scene graph, gripper interface and wrist camera (the "hardware").

`build_station(scenario)` returns a `Station` whose `diagram` exposes the ports of
ARCHITECTURE.md:

inputs   ``ur5e.actuation`` (6 joint torques), ``gripper.command`` (opening width, m; below 0
         down to ``full_squeeze_command_m``: closed with the full force at any opening),
         ``applied_spatial_force`` (optional: the simulated person's hold on an object)
outputs  ``ur5e.state`` (q 6, v 6), ``gripper.state`` (width, width rate),
         ``camera.rgb_image``, ``camera.depth_image`` (32F, m), ``camera.label_image``,
         ``camera.X_WC``, ``body_poses``, ``body_spatial_velocities``, ``contact_results``

The label image and body poses are ground truth, for evaluation only. Contact:
point contact for the arm and table, compliant hydroelastic for the finger pads
and the objects. `build_holding_diagram` adds the joint PD that holds the arm at
its observation pose and a constant gripper command (what `simulate` runs until
the handover controllers exist).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import (
    ClippingRange,
    CollisionFilterDeclaration,
    ColorRenderCamera,
    DepthRange,
    DepthRenderCamera,
    FramePoseVector,
    GeometryFrame,
    GeometryInstance,
    GeometrySet,
    LightParameter,
    MakeRenderEngineVtk,
    Meshcat,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    PerceptionProperties,
    RenderCameraCore,
    RenderEngineVtkParams,
    RenderLabel,
    Role,
    RoleAssign,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import BodyIndex, FixedOffsetFrame, ModelInstanceIndex, PdControllerGains, SpatialInertia
from pydrake.systems.controllers import InverseDynamics, PidController
from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Adder, ConstantVectorSource, MatrixGain, Saturation
from pydrake.systems.sensors import CameraInfo, RgbdSensor

from handover_drake.gripper import GRASP_FRAME_IN_TOOL0_M, STROKE_M
from handover_drake.models.catalog import MODELS_DIR, PACKAGE_NAME, Catalog, object_sdf
from handover_drake.scenario import ObjectPlacement, Scenario, catalog_of
from handover_drake.scenes import resolve_objects

UR5E_URDF = MODELS_DIR / "ur5e" / "ur5e.urdf"
GRIPPER_SDF = MODELS_DIR / "gripper" / "parallel_gripper.sdf"
TABLE_TEMPLATE = MODELS_DIR / "table" / "table.sdf.in"
WRIST_LINKS = ("wrist_1_link", "wrist_2_link", "wrist_3_link")
GRIPPER_BODIES = ("gripper_base", "left_finger", "right_finger")
GRIPPER_MASS_KG, GRIPPER_COM_Z_M = 0.9, 0.0533  # the gripper as one payload (base 0.8 kg at 45 mm, fingers at 120 mm)

# Render labels: fixed ones for the robot and table, then one per object part.
LABEL_TABLE, LABEL_ROBOT, LABEL_GRIPPER = 1, 2, 3
LABEL_OBJECT_BASE, LABEL_PARTS_PER_OBJECT = 100, 10


@dataclass(frozen=True)
class PlacedInstance:
    """An object in the built station (for evaluation and display only)."""

    name: str                 # model instance name, e.g. "obj3_mug"
    class_name: str
    colour: str
    scale: float
    X_WO: RigidTransform
    part_labels: dict[str, int]


@dataclass
class Station:
    """The built station diagram and handles into it."""

    diagram: Diagram
    plant: MultibodyPlant
    scene_graph: object
    scenario: Scenario
    objects: list[PlacedInstance]
    ur5e: ModelInstanceIndex
    gripper: ModelInstanceIndex
    label_names: dict[int, str] = field(default_factory=dict)   # label -> "obj3_mug/handle"
    meshcat: Meshcat | None = None
    control_plants: list[MultibodyPlant] = field(default_factory=list)  # models borrowed by controllers
    catalog: Catalog | None = None       # the world's classes (the shipped and the scenario's catalogs)


def table_pose(scenario: Scenario) -> RigidTransform:
    """X_WT: the table frame (centre of the top surface, z up) in world."""
    return RigidTransform(RotationMatrix.MakeZRotation(np.radians(scenario.table.yaw_deg)),
                          np.asarray(scenario.table.center_xyz, float))


def object_pose(X_WT: RigidTransform, placement: ObjectPlacement) -> RigidTransform:
    """X_WO of an object resting on the table at its placement."""
    X_TO = RigidTransform(RotationMatrix.MakeZRotation(np.radians(placement.yaw_deg)),
                          [placement.xy[0], placement.xy[1], 0.0])
    return X_WT @ X_TO


def robot_base_pose(scenario: Scenario) -> RigidTransform:
    """X_WB: the UR5e's base_link in world."""
    return RigidTransform(RotationMatrix.MakeZRotation(np.radians(scenario.robot.base_yaw_deg)),
                          np.asarray(scenario.robot.base_xyz, float))


def make_parser(plant: MultibodyPlant) -> Parser:
    parser = Parser(plant)
    parser.package_map().Add(PACKAGE_NAME, str(MODELS_DIR))
    return parser


def add_gripper(plant: MultibodyPlant, parent_frame, X_PG: RigidTransform | None = None,
                couple_fingers: bool = True) -> ModelInstanceIndex:
    """The parallel gripper with `gripper_base` welded to a frame; fingers coupled (discrete plants)."""
    gripper = make_parser(plant).AddModels(str(GRIPPER_SDF))[0]
    plant.WeldFrames(parent_frame, plant.GetFrameByName("gripper_base", gripper), X_PG or RigidTransform())
    if couple_fingers:
        plant.AddCouplerConstraint(joint0=plant.GetJointByName("right_finger_joint", gripper),
                                   joint1=plant.GetJointByName("left_finger_joint", gripper),
                                   gear_ratio=1.0, offset=0.0)
    return gripper


def add_arm_and_gripper(plant: MultibodyPlant, scenario: Scenario,
                        couple_fingers: bool = True) -> tuple[ModelInstanceIndex, ModelInstanceIndex]:
    """UR5e welded at its base pose, gripper bolted to tool0."""
    ur5e = make_parser(plant).AddModels(str(UR5E_URDF))[0]
    X_WB = robot_base_pose(scenario)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", ur5e), X_WB)
    gripper = add_gripper(plant, plant.GetFrameByName("tool0", ur5e), couple_fingers=couple_fingers)
    return ur5e, gripper


def configure_gripper_actuator(plant: MultibodyPlant, gripper: ModelInstanceIndex, scenario: Scenario) -> None:
    """Actuate the left finger with a force-limited PD; set the initial width."""
    actuator = plant.GetJointActuatorByName("left_finger_joint", gripper)
    actuator.set_effort_limit(2.0 * scenario.gripper.force_limit_n)
    # Coupled fingers: the actuator's force is shared by both pads, so each
    # squeezes with at most half of it, i.e. force_limit_n.
    actuator.set_controller_gains(PdControllerGains(p=scenario.gripper.kp_n_per_m, d=scenario.gripper.kd_ns_per_m))
    for name in ("left_finger_joint", "right_finger_joint"):
        plant.GetJointByName(name, gripper).set_default_translation(scenario.gripper.initial_width_m / 2)


def _filter_gripper_wrist_collisions(plant: MultibodyPlant, scene_graph, ur5e, gripper) -> None:
    bodies = [plant.GetBodyByName(n, gripper) for n in GRIPPER_BODIES]
    bodies += [plant.GetBodyByName(n, ur5e) for n in WRIST_LINKS]
    geometries = plant.CollectRegisteredGeometries(bodies)
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(geometries))


def _filter_pads_from_the_table(plant: MultibodyPlant, scene_graph, gripper, table: ModelInstanceIndex) -> None:
    """The pads' compliant boxes reach `gripper.PAD_FIELD_PAST_TIP_M` past their tips (so their pressure field
    presses across a thin edge pinched at the tips instead of pushing it out): that reach is no pad to the
    table, which meets the fingers' rigid boxes at the real tips."""
    inspector = scene_graph.model_inspector()
    fingers = [name for name in GRIPPER_BODIES if name.endswith("_finger")]
    pads = [g for name in fingers
            for g in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(name, gripper).index()),
                                             Role.kProximity)
            if inspector.GetName(g).split("::")[-1] == "pad"]
    table_geometries = plant.CollectRegisteredGeometries([plant.get_body(b) for b in plant.GetBodyIndices(table)])
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(GeometrySet(pads), table_geometries))


def _filter_feet_from_the_robot(plant: MultibodyPlant, scene_graph, models: list[ModelInstanceIndex], ur5e,
                                gripper) -> None:
    """The objects' support spheres (`foot_k`) touch the table, never the robot. They are a simulation
    device (a flat face on the table gets one point contact and creeps) that sits at the footprint's
    corners: squeezed by the pads at an object's lower edge, two point contacts (no torsional friction)
    carried the grip and the object turned about them on the lift (Table 6: a medium clamp's 60 N went
    through two feet, 0.8 N through its body)."""
    inspector = scene_graph.model_inspector()
    feet = []
    for model in models:
        for body_index in plant.GetBodyIndices(model):
            frame_id = plant.GetBodyFrameIdOrThrow(body_index)
            feet += [g for g in inspector.GetGeometries(frame_id, Role.kProximity)
                     if inspector.GetName(g).split("::")[-1].startswith("foot_")]
    robot = plant.CollectRegisteredGeometries([plant.get_body(b) for m in (ur5e, gripper)
                                               for b in plant.GetBodyIndices(m)])
    scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeBetween(GeometrySet(feet), robot))


def _relabel(plant: MultibodyPlant, scene_graph, model: ModelInstanceIndex, label_of) -> None:
    """Give each perception geometry of a model the label `label_of(geometry name)`."""
    inspector = scene_graph.model_inspector()
    for body_index in plant.GetBodyIndices(model):
        frame_id = plant.GetBodyFrameIdOrThrow(body_index)
        for geometry_id in inspector.GetGeometries(frame_id, Role.kPerception):
            props = PerceptionProperties(inspector.GetPerceptionProperties(geometry_id))
            props.UpdateProperty("label", "id", RenderLabel(label_of(inspector.GetName(geometry_id))))
            # Perception roles cannot be replaced in place: remove, then assign anew.
            scene_graph.RemoveRole(plant.get_source_id(), geometry_id, Role.kPerception)
            scene_graph.AssignRole(plant.get_source_id(), geometry_id, props, RoleAssign.kNew)


def full_squeeze_command_m(gripper_config) -> float:
    """The width command that squeezes each pad with the full force limit F at any opening: -4 F / kp.

    The driven finger's PD pushes with kp (width - command) / 2, shared by the two coupled pads, and
    saturates at 2 F: a command of 0 squeezed an object narrower than 4 F / kp (12 mm at 60 N) with only
    kp width / 4 (scissors 8 mm across: 40 N, falling as the pads sank in). A 2F-85 applies its force
    setting whatever the opening (Robotiq 2F-85 manual: force control 20-235 N, independent of position).
    """
    return -4.0 * gripper_config.force_limit_n / gripper_config.kp_n_per_m


def add_gripper_interface(builder: DiagramBuilder, plant: MultibodyPlant, gripper: ModelInstanceIndex,
                          min_command_m: float = 0.0):
    """Width command -> finger set-point, and finger state -> (width, width rate).

    The fingers are coupled and only the left joint is driven, so the set-point
    is (width / 2, 0) for that joint, the command clipped to `min_command_m` (below 0: a squeeze,
    `full_squeeze_command_m`) - 85 mm; the width is q_left + q_right. Drake C++ primitives: these run
    every step.
    """
    clip = builder.AddNamedSystem("gripper_command_clip", Saturation([min_command_m], [STROKE_M]))
    setpoint = builder.AddNamedSystem("gripper_setpoint", MatrixGain(np.array([[0.5], [0.0]])))
    builder.Connect(clip.get_output_port(), setpoint.get_input_port())
    builder.Connect(setpoint.get_output_port(), plant.get_desired_state_input_port(gripper))
    width = builder.AddNamedSystem("gripper_width", MatrixGain(np.array([[1.0, 1.0, 0.0, 0.0],
                                                                        [0.0, 0.0, 1.0, 1.0]])))
    builder.Connect(plant.get_state_output_port(gripper), width.get_input_port())
    return clip, width


def camera_cores(scenario: Scenario) -> tuple[ColorRenderCamera, DepthRenderCamera]:
    c = scenario.camera
    info = CameraInfo(width=c.width, height=c.height, focal_x=c.fx, focal_y=c.fy,
                      center_x=(c.width - 1) / 2.0, center_y=(c.height - 1) / 2.0)
    core = RenderCameraCore("vtk", info, ClippingRange(0.01, c.depth_max_m + 1.0), RigidTransform())
    return ColorRenderCamera(core, False), DepthRenderCamera(core, DepthRange(c.depth_min_m, c.depth_max_m))


def build_station(scenario: Scenario, meshcat: Meshcat | None = None) -> Station:
    """Build the station Diagram for a validated scenario: the plant (arm, gripper, table, objects), the
    gripper's interface, the wrist camera, Meshcat if given, and the exported ports (`_export_ports`)."""
    catalog = catalog_of(scenario)
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(time_step=scenario.plant.time_step_s,
                                  discrete_contact_approximation=scenario.plant.discrete_contact_approximation,
                                  contact_model=scenario.plant.contact_model,
                                  stiction_tolerance=scenario.plant.stiction_tolerance_m_s)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    ur5e, gripper = add_arm_and_gripper(plant, scenario)
    configure_gripper_actuator(plant, gripper, scenario)

    parser = make_parser(plant)
    sx, sy = scenario.table.size_m
    table_text = TABLE_TEMPLATE.read_text().format(sx=sx, sy=sy, lx=sx / 2 - 0.03, ly=sy / 2 - 0.03)
    table = parser.AddModelsFromString(table_text, "sdf")[0]
    X_WT = table_pose(scenario)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table_top", table), X_WT)

    objects, models, label_names = _add_objects(plant, scene_graph, parser, catalog,
                                                resolve_objects(scenario, catalog), X_WT)
    _relabel(plant, scene_graph, table, lambda _: LABEL_TABLE)
    _relabel(plant, scene_graph, ur5e, lambda _: LABEL_ROBOT)
    _relabel(plant, scene_graph, gripper, lambda _: LABEL_GRIPPER)
    label_names.update({LABEL_TABLE: "table", LABEL_ROBOT: "ur5e", LABEL_GRIPPER: "gripper"})
    _filter_gripper_wrist_collisions(plant, scene_graph, ur5e, gripper)
    _filter_feet_from_the_robot(plant, scene_graph, models, ur5e, gripper)
    _filter_pads_from_the_table(plant, scene_graph, gripper, table)
    plant.Finalize()
    plant.SetDefaultPositions(ur5e, np.asarray(scenario.robot.observation_q, float))

    command, width = add_gripper_interface(builder, plant, gripper, full_squeeze_command_m(scenario.gripper))
    camera = _add_wrist_camera(builder, plant, scene_graph, gripper, scenario)
    if meshcat is not None:
        MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, MeshcatVisualizerParams())
    _export_ports(builder, plant, ur5e, command, width, camera, list(zip(objects, models)))
    diagram = builder.Build()
    diagram.set_name("station")
    return Station(diagram, plant, scene_graph, scenario, objects, ur5e, gripper, label_names, meshcat, catalog=catalog)


def _add_objects(plant, scene_graph, parser, catalog, placements, X_WT):
    """The placed objects, each its own model instance named obj<k>_<class>, at rest on the table, its parts
    labelled: (the placed instances, their model instances, label -> "name/part")."""
    objects: list[PlacedInstance] = []
    models: list[ModelInstanceIndex] = []
    label_names: dict[int, str] = {}
    for k, placement in enumerate(placements):
        cls = catalog.get(placement.class_name)
        name = f"obj{k}_{cls.name}"
        model = parser.AddModelsFromString(object_sdf(cls, placement.colour, placement.scale, name, catalog), "sdf")[0]
        models.append(model)
        X_WO = object_pose(X_WT, placement)
        plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName("body", model), X_WO)
        part_labels = {part: LABEL_OBJECT_BASE + LABEL_PARTS_PER_OBJECT * k + j
                       for j, part in enumerate(cls.parts)}
        _relabel(plant, scene_graph, model, lambda geometry_name, labels=part_labels: labels[geometry_name.split("::")[-1]])
        label_names.update({label: f"{name}/{part}" for part, label in part_labels.items()})
        objects.append(PlacedInstance(name, cls.name, placement.colour, placement.scale, X_WO, part_labels))
    return objects, models, label_names


def _add_wrist_camera(builder, plant, scene_graph, gripper, scenario: Scenario) -> RgbdSensor:
    """The wrist camera on the gripper's camera frame, rendered by VTK from a scene graph of its own
    (`_add_render_scene`): the plant's scene graph keeps no renderer, so a step of the physics doesn't move
    the renderer's 3 actors a geometry (a quarter of the station's time at 500 Hz); the camera's scene takes
    the bodies' poses only when a picture is asked for."""
    render_scene, frame_of_body = _add_render_scene(builder, plant, scene_graph)
    render_scene.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams(
        backend=scenario.camera.renderer_backend,
        # Room light from above plus a dimmer lamp on the camera: shapes read as 3D.
        lights=[LightParameter(type="directional", frame="world", direction=[0.3, -0.4, -1.0], intensity=0.9),
                LightParameter(type="point", frame="camera", position=[0.0, 0.0, 0.0], intensity=0.35,
                               attenuation_values=[1.0, 0.0, 0.0])])))
    camera_frame = plant.GetFrameByName("camera_frame", gripper)
    color, depth = camera_cores(scenario)
    camera = builder.AddNamedSystem("wrist_camera", RgbdSensor(
        parent_id=frame_of_body[int(camera_frame.body().index())],
        X_PB=camera_frame.GetFixedPoseInBodyFrame(), color_camera=color, depth_camera=depth))
    builder.Connect(render_scene.get_query_output_port(), camera.query_object_input_port())
    return camera


class BodyFramePoses(LeafSystem):
    """``body_poses`` (the plant's, by body index) -> ``frame_poses`` (the render scene's frames): evaluated
    only when the camera renders."""

    def __init__(self, frames: list[tuple[object, int]]):
        super().__init__()
        self._frames = frames             # (the render scene's FrameId, the plant's body index)
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self.DeclareAbstractOutputPort("frame_poses", lambda: AbstractValue.Make(FramePoseVector()), self._calc)

    def _calc(self, context, output) -> None:
        X_WB = self._poses.Eval(context)
        poses = output.get_mutable_value()
        poses.clear()
        for frame_id, body in self._frames:
            poses.set_value(frame_id, X_WB[body])


def _add_render_scene(builder, plant, scene_graph):
    """A second SceneGraph holding a copy of every perception geometry of the plant's (its shape, pose in its
    body's frame and perception properties, labels included, body by body), one frame a body, posed
    from the plant's ``body_poses``: (the render scene, the plant's body index -> the render scene's FrameId)."""
    render_scene = builder.AddNamedSystem("render_scene", SceneGraph())
    source = render_scene.RegisterSource("station_bodies")
    inspector = scene_graph.model_inspector()
    frame_of_body = {}
    for body_index in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(body_index))
        if body_index > 0:                   # the world's own geometry is anchored
            frame_of_body[body_index] = render_scene.RegisterFrame(source,
                                                                   GeometryFrame(body.scoped_name().get_full()))
        frame_id = frame_of_body.get(body_index, render_scene.world_frame_id())
        for geometry_id in inspector.GetGeometries(plant.GetBodyFrameIdOrThrow(body.index()), Role.kPerception):
            copy = GeometryInstance(inspector.GetPoseInFrame(geometry_id), inspector.GetShape(geometry_id),
                                    inspector.GetName(geometry_id))
            copy.set_perception_properties(PerceptionProperties(inspector.GetPerceptionProperties(geometry_id)))
            render_scene.RegisterGeometry(source, frame_id, copy)
    poses = builder.AddNamedSystem("render_scene_poses", BodyFramePoses(
        [(frame_id, body_index) for body_index, frame_id in frame_of_body.items()]))
    builder.Connect(plant.get_body_poses_output_port(), poses.get_input_port())
    builder.Connect(poses.get_output_port(), render_scene.get_source_pose_port(source))
    return render_scene, frame_of_body


def _export_ports(builder, plant, ur5e, command, width, camera, placed_models) -> None:
    """The station's ports, in docs/ARCHITECTURE.md's order (`placed_models`: each object and its model instance)."""
    builder.ExportInput(plant.get_actuation_input_port(ur5e), "ur5e.actuation")
    builder.ExportInput(command.get_input_port(), "gripper.command")
    builder.ExportOutput(plant.get_state_output_port(ur5e), "ur5e.state")
    builder.ExportOutput(width.get_output_port(), "gripper.state")
    builder.ExportOutput(camera.color_image_output_port(), "camera.rgb_image")
    builder.ExportOutput(camera.depth_image_32F_output_port(), "camera.depth_image")
    builder.ExportOutput(camera.label_image_output_port(), "camera.label_image")
    builder.ExportOutput(camera.body_pose_in_world_output_port(), "camera.X_WC")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(plant.get_body_spatial_velocities_output_port(), "body_spatial_velocities")
    builder.ExportOutput(plant.get_state_output_port(), "plant.state")     # every position, then every velocity
    for placed, model in placed_models:        # one object's free body: [quaternion, position, w, v] (13)
        builder.ExportOutput(plant.get_state_output_port(model), f"{placed.name}.state")
    builder.ExportInput(plant.get_applied_spatial_force_input_port(), "applied_spatial_force")


def make_arm_plant(scenario: Scenario) -> MultibodyPlant:
    """The arm and the full gripper model (fingers uncoupled), no table or objects: for IK."""
    plant = MultibodyPlant(time_step=0.0)
    add_arm_and_gripper(plant, scenario, couple_fingers=False)
    plant.Finalize()
    return plant


def make_arm_control_plant(scenario: Scenario) -> MultibodyPlant:
    """The controllers' model: the arm with the gripper as one rigid payload on tool0.

    Six positions and velocities, like `ur5e.state`; no table, no objects. It has the
    gripper's `grasp_frame` (between the pads) on tool0.
    """
    plant = MultibodyPlant(time_step=0.0)
    ur5e = make_parser(plant).AddModels(str(UR5E_URDF))[0]
    X_WB = robot_base_pose(scenario)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base_link", ur5e), X_WB)
    payload = plant.AddRigidBody("gripper_payload", ur5e, SpatialInertia.SolidBoxWithMass(
        GRIPPER_MASS_KG, 0.12, 0.05, 0.12))
    plant.WeldFrames(plant.GetFrameByName("tool0", ur5e), payload.body_frame(),
                     RigidTransform([0.0, 0.0, GRIPPER_COM_Z_M]))
    plant.AddFrame(FixedOffsetFrame("grasp_frame", plant.GetFrameByName("tool0", ur5e),
                                    RigidTransform([0.0, 0.0, GRASP_FRAME_IN_TOOL0_M]), ur5e))
    plant.Finalize()
    return plant


def add_joint_hold(builder: DiagramBuilder, station: Station, q_desired) -> None:
    """Joint PD plus gravity compensation holding the arm at q_desired (all Drake C++ systems).

    tau = clip(kp (q_d - q) - kd v + g(q), -effort limit, +effort limit)
    """
    scenario = station.scenario
    arm = make_arm_control_plant(scenario)
    station.control_plants.append(arm)   # InverseDynamics only borrows the plant
    limits = np.array([arm.get_joint_actuator(i).effort_limit() for i in arm.GetJointActuatorIndices()])
    state = station.diagram.GetOutputPort("ur5e.state")
    desired = builder.AddNamedSystem("hold_setpoint", ConstantVectorSource(
        np.concatenate([np.asarray(q_desired, float), np.zeros(6)])))
    pd = builder.AddNamedSystem("hold_pd", PidController(
        kp=np.asarray(scenario.robot.hold_kp, float), ki=np.zeros(6), kd=np.asarray(scenario.robot.hold_kd, float)))
    gravity = builder.AddNamedSystem("hold_gravity", InverseDynamics(
        arm, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    total = builder.AddNamedSystem("hold_sum", Adder(2, 6))
    clip = builder.AddNamedSystem("hold_effort_limit", Saturation(-limits, limits))
    builder.Connect(state, pd.get_input_port_estimated_state())
    builder.Connect(desired.get_output_port(), pd.get_input_port_desired_state())
    builder.Connect(state, gravity.get_input_port_estimated_state())
    builder.Connect(pd.get_output_port_control(), total.get_input_port(0))
    builder.Connect(gravity.get_output_port_generalized_force(), total.get_input_port(1))
    builder.Connect(total.get_output_port(), clip.get_input_port())
    builder.Connect(clip.get_output_port(), station.diagram.GetInputPort("ur5e.actuation"))


def build_holding_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> tuple[Diagram, Station]:
    """Station + joint hold at the observation pose + a constant gripper width."""
    builder = DiagramBuilder()
    station = build_station(scenario, meshcat)
    builder.AddNamedSystem("station", station.diagram)
    add_joint_hold(builder, station, scenario.robot.observation_q)
    width = builder.AddNamedSystem("gripper_width_command", ConstantVectorSource([scenario.gripper.initial_width_m]))
    builder.Connect(width.get_output_port(), station.diagram.GetInputPort("gripper.command"))
    for name in ("camera.rgb_image", "camera.depth_image", "camera.label_image", "camera.X_WC",
                 "ur5e.state", "gripper.state", "body_poses", "contact_results"):
        builder.ExportOutput(station.diagram.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("holding")
    return diagram, station
