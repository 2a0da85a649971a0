"""The handover Diagram (paper, Algorithm 3): the station and the LeafSystems, wired.

`build_handover_diagram` is the station, the robot's side (`add_robot_side`: heatmap, parser,
selector, planner, supervisor, controller), built once, and a person front end plugged into its
ports (`add_simulated_person`: the simulated user and hand; the live person is another).
`build_motion_diagram` wires the motion half: station + `HandoverSupervisor` +
`RmpController` (+ the person's `SimulatedHand`), with the grasp from a source port (a fixed
`GraspResult`, e.g. the stability protocol or a test). Loggers record the arm state,
gripper width, phase and clearances for the motion report (`evaluation/motion.py`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from handover_drake.arm_model import ArmModel
from handover_drake.messages import GraspResult
from handover_drake.person.hand import HandConfig, HandModel
from handover_drake.person.hand import hand_config as make_hand_config
from handover_drake.rmp.policy import HandoverPolicy, PolicyConfig
from handover_drake.scenario import Scenario
from handover_drake.settings import (intrinsics, make_ik, make_route, monitor_of, planner_config, policy_config,
                                     supervisor_config)
from handover_drake.station import Station, build_station
from handover_drake.supervision import HandoverSequence, SupervisorConfig
from handover_drake.systems.command_parser import CommandParser
from handover_drake.systems.gaze_heatmap import GazeHeatmap
from handover_drake.systems.grasp_planner import GraspPlanner
from handover_drake.systems.handover_supervisor import HandoverSupervisor
from handover_drake.systems.object_selector import ObjectSelector
from handover_drake.systems.ports import constant_source
from handover_drake.systems.rmp_controller import RmpController
from handover_drake.systems.simulated_hand import SimulatedHand
from handover_drake.systems.simulated_user import SimulatedUser

if TYPE_CHECKING:
    from handover_drake.monitor.picture_worker import ProcessPictures

LOG_PERIOD_S = 0.01


@dataclass
class MotionDiagram:
    """The built diagram and handles to its parts and loggers."""

    diagram: Diagram
    station: Station
    arm: ArmModel
    supervisor: HandoverSupervisor
    controller: RmpController
    hand: SimulatedHand | None
    loggers: dict = field(default_factory=dict)
    target: str | None = None             # the requested object's model instance (evaluation only)


def hold_point(station: Station, target: str, part: str | None) -> np.ndarray:
    """Where the person holds the object, in its frame: the part's box centre (the standard part if none)."""
    placed = next(o for o in station.objects if o.name == target)
    cls = station.catalog.get(placed.class_name)
    info = cls.parts.get(part or cls.standard_part) or next(iter(cls.parts.values()))
    return 0.5 * (np.array(info.aabb_min) + np.array(info.aabb_max)) * placed.scale


def add_arm_control(builder: DiagramBuilder, station: Station, scenario: Scenario, grasp_port,
                    supervisor: SupervisorConfig | None = None,
                    policy: PolicyConfig | None = None) -> tuple[HandoverSupervisor, RmpController, ArmModel]:
    """The robot's motion: the supervisor and the RMP controller, wired to the station and to `grasp_port`.
    The supervisor's ``person`` input is left for a person front end (`add_person_hand`)."""
    arm = ArmModel.for_scenario(scenario)
    q0 = np.asarray(scenario.robot.observation_q, float)
    reaching = planner_config(scenario)
    core = HandoverSequence(arm.grasp_pose(q0), q0, supervisor or supervisor_config(scenario),
                            make_ik(scenario, reaching), make_route(scenario, reaching))
    sup = builder.AddNamedSystem("handover_supervisor", HandoverSupervisor(core, arm))
    ctrl = builder.AddNamedSystem("rmp_controller", RmpController(
        arm, HandoverPolicy(arm.lower, arm.upper, policy or policy_config(scenario), posture_q=q0)))
    d = station.diagram
    builder.Connect(d.GetOutputPort("ur5e.state"), ctrl.GetInputPort("ur5e.state"))
    builder.Connect(sup.GetOutputPort("X_WG_desired"), ctrl.GetInputPort("X_WG_desired"))
    builder.Connect(sup.GetOutputPort("obstacles"), ctrl.GetInputPort("obstacles"))
    builder.Connect(sup.GetOutputPort("q_desired"), ctrl.GetInputPort("q_desired"))
    builder.Connect(d.GetOutputPort("gripper.state"), ctrl.GetInputPort("gripper.state"))
    builder.Connect(ctrl.GetOutputPort("ur5e.actuation"), d.GetInputPort("ur5e.actuation"))
    builder.Connect(sup.GetOutputPort("gripper.command"), d.GetInputPort("gripper.command"))
    builder.Connect(d.GetOutputPort("ur5e.state"), sup.GetInputPort("ur5e.state"))
    builder.Connect(d.GetOutputPort("gripper.state"), sup.GetInputPort("gripper.state"))
    builder.Connect(grasp_port, sup.GetInputPort("grasp"))
    return sup, ctrl, arm


def hand_model_for(station: Station, scenario: Scenario, target: str, person_part: str | None = None,
                   hand_config: HandConfig | None = None) -> tuple[HandModel, object]:
    """The simulated hand's model for taking `target` by `person_part`, and the object's body index."""
    plant = station.plant
    body = plant.GetBodyByName("body", plant.GetModelInstanceByName(target))
    placed = next(o for o in station.objects if o.name == target)
    cls = station.catalog.get(placed.class_name)
    mass = cls.mass_at(placed.scale)
    com_O = cls.com * placed.scale
    X_WO = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), body).GetAsMatrix4()
    model = HandModel(hand_config or make_hand_config(scenario), hold_point(station, target, person_part), mass,
                      cls.inertia_unit_mass * mass * placed.scale ** 2, com_O,
                      rest_com_W=X_WO[:3, :3] @ com_O + X_WO[:3, 3])
    return model, body.index()


def connect_hand(builder: DiagramBuilder, station: Station, supervisor: HandoverSupervisor,
                 hand: SimulatedHand) -> SimulatedHand:
    """The hand added and wired: it reads the station, pushes on the object, tells the supervisor where the
    person is (its ``person`` input)."""
    from pydrake.systems.primitives import Multiplexer

    from handover_drake.systems.simulated_hand import FREE_BODY_STATE

    d, plant = station.diagram, station.plant
    builder.AddNamedSystem("simulated_hand", hand)
    states = [d.GetOutputPort(f"{plant.GetModelInstanceName(plant.get_body(body).model_instance())}.state")
              for body in hand.body_indices]
    if len(states) == 1:
        builder.Connect(states[0], hand.GetInputPort("object_states"))
    else:
        stack = builder.AddNamedSystem("object_states", Multiplexer([FREE_BODY_STATE] * len(states)))
        for k, port in enumerate(states):
            builder.Connect(port, stack.get_input_port(k))
        builder.Connect(stack.get_output_port(), hand.GetInputPort("object_states"))
        builder.Connect(d.GetOutputPort("body_poses"), hand.GetInputPort("body_poses"))
    builder.Connect(d.GetOutputPort("gripper.state"), hand.GetInputPort("gripper.state"))
    builder.Connect(hand.GetOutputPort("applied_spatial_force"), d.GetInputPort("applied_spatial_force"))
    builder.Connect(hand.GetOutputPort("person"), supervisor.GetInputPort("person"))
    return hand


def add_person_hand(builder: DiagramBuilder, station: Station, scenario: Scenario, supervisor: HandoverSupervisor,
                    target: str, person_part: str | None = None,
                    hand_config: HandConfig | None = None) -> SimulatedHand:
    """The simulated person's hand that takes `target` by `person_part`: it reads the station, pushes on
    the object and tells the supervisor where the person is (its ``person`` input)."""
    model, body = hand_model_for(station, scenario, target, person_part, hand_config)
    return connect_hand(builder, station, supervisor, SimulatedHand(model, body))


def add_motion_loggers(builder: DiagramBuilder, station: Station, sup, ctrl) -> dict:
    """Loggers of the arm, the gripper, the phase, the clearances and the commanded torques, named `log.<key>`."""
    d = station.diagram
    ports = {"state": d.GetOutputPort("ur5e.state"), "gripper": d.GetOutputPort("gripper.state"),
             "phase": sup.GetOutputPort("phase"), "clearance": ctrl.GetOutputPort("clearance"),
             "torque": ctrl.GetOutputPort("ur5e.actuation")}
    loggers = {key: LogVectorOutput(port, builder, LOG_PERIOD_S) for key, port in ports.items()}
    for key, logger in loggers.items():
        logger.set_name(f"log.{key}")
    return loggers


def build_motion_diagram(scenario: Scenario, grasp: GraspResult, target: str | None = None,
                         person_part: str | None = None, hand_config: HandConfig | None = None,
                         supervisor: SupervisorConfig | None = None, meshcat: Meshcat | None = None) -> MotionDiagram:
    """Station + supervisor + RMP controller (+ the person's hand), driven by a fixed grasp."""
    builder = DiagramBuilder()
    station = build_station(scenario, meshcat)
    builder.AddNamedSystem("station", station.diagram)
    source = builder.AddSystem(constant_source(grasp, "grasp_source"))
    sup, ctrl, arm = add_arm_control(builder, station, scenario, source.get_output_port(), supervisor)
    hand = None if target is None else add_person_hand(builder, station, scenario, sup, target, person_part,
                                                       hand_config)
    loggers = add_motion_loggers(builder, station, sup, ctrl)
    for name in ("body_poses", "gripper.state", "ur5e.state"):
        builder.ExportOutput(station.diagram.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("handover_motion")
    return MotionDiagram(diagram, station, arm, sup, ctrl, hand, loggers, target)


# --- The whole handover (Algorithm 3) -------------------------------------------------------------


@dataclass(frozen=True)
class HandoverRequest:
    """What the simulated person wants and says. `target` (a model instance name) and `hold_part` are the
    person's own knowledge, for the simulated user and hand only; the robot hears `command` and sees gaze."""

    command: str
    target: str
    hold_part: str | None = None        # the part the person will take it by (None: its standard part)
    willing: bool = True                # False: a person who never takes the object
    participant: str = "participant_1"
    seed: int = 0


@dataclass
class HandoverDiagram(MotionDiagram):
    request: HandoverRequest | None = None       # the simulated person's (None: a live person)
    user: object = None                          # SimulatedUser, or the live person's `LiveSystems`
    heatmap: object = None
    parser: object = None
    selector: object = None
    planner: object = None
    view: object = None                 # the ground-truth camera view the person looked at (evaluation)
    publisher: object = None            # the monitor page's `MonitorPublisher`, if it has one


DEMO_PREFERENCE = ("mug", "flashlight", "mustard_bottle", "spray_bottle", "power_drill", "hammer")


def default_request(scenario: Scenario, view=None) -> HandoverRequest:
    """The demo's request: the person asks for an object in view (one with parts to choose between,
    by `DEMO_PREFERENCE`) and says which part they will hold: not the one the robot should take."""
    from handover_drake.person.scene_truth import render_view
    from handover_drake.scenario import catalog_of

    view = view or render_view(scenario)
    catalog = catalog_of(scenario)
    ranked = sorted(view.objects, key=lambda o: DEMO_PREFERENCE.index(o.class_name)
                    if o.class_name in DEMO_PREFERENCE else len(DEMO_PREFERENCE))
    target = ranked[0]
    cls = catalog.get(target.class_name)
    name = cls.name.replace("_", " ")
    if target.class_name in DEMO_PREFERENCE:
        others = [p for p in cls.parts if p != cls.standard_part]
        hold = cls.standard_part if cls.standard_part != "body" or not others else others[0]
        return HandoverRequest(f"Hand me the {name}, I want to hold the {hold}.", target.name, hold)
    return HandoverRequest(f"Please give me the {name}.", target.name, cls.standard_part)


def request_for_target(view, target: str, scenario: Scenario) -> HandoverRequest:
    """"Please give me the X." for the object in view named `target`: a class ("banana") or an instance
    ("obj0_banana"). Raises ValueError naming what is in view when it is not there."""
    from handover_drake.scenario import catalog_of

    names = [o.name for o in view.objects]
    match = [n for n in names if n == target or n.split("_", 1)[1] == target.replace(" ", "_")]
    if not match:
        raise ValueError(f"{target!r} is not in view; in view: {', '.join(names)}")
    cls = catalog_of(scenario).get(match[0].split("_", 1)[1])
    return HandoverRequest(f"Please give me the {cls.name.replace('_', ' ')}.", match[0], cls.standard_part)


@dataclass
class RobotSide:
    """The robot's systems of the handover Diagram, and the inputs a person front end drives: the gaze
    heatmap's ``gaze_direction`` and ``head_position``, the parser's ``utterance`` and the supervisor's
    ``person``; the heatmap's ``pixel_of_interest`` is what the monitor shows the person."""

    heatmap: GazeHeatmap
    parser: CommandParser
    selector: ObjectSelector
    planner: GraspPlanner
    supervisor: HandoverSupervisor
    controller: RmpController
    arm: ArmModel


def add_robot_side(builder: DiagramBuilder, station: Station, scenario: Scenario,
                   warm_up: bool = False) -> RobotSide:
    """GazeHeatmap + CommandParser + ObjectSelector + GraspPlanner + HandoverSupervisor + RmpController,
    wired to each other and the station (the robot's side, whoever the person is). `warm_up`: the selector and
    the planner load what a request needs (Open3D, the class templates, the planner's compiled kernels: about
    1 s) now, not in the first request (a live person's first command is not kept waiting for them; a
    simulated episode pays the same either way, and starts sooner without)."""
    from handover_drake.perception.gaze import GazeSmoother

    d = station.diagram
    image_size = (scenario.camera.width, scenario.camera.height)
    heatmap = builder.AddNamedSystem("gaze_heatmap", GazeHeatmap(GazeSmoother(
        monitor_of(scenario), image_size, scenario.gaze.beta, scenario.gaze.sigma_px), 1.0 / scenario.gaze.rate_hz))
    parser = builder.AddNamedSystem("command_parser", CommandParser())
    detector = None                     # the shipped classes' (a scenario's known user classes learned on top)
    if scenario.catalogs:
        from handover_drake.models.learning import robot_detector
        detector = robot_detector(scenario)
    selector = builder.AddNamedSystem("object_selector", ObjectSelector(intrinsics(scenario), detector,
                                                                        warm_up=warm_up))
    planner = builder.AddNamedSystem("grasp_planner", GraspPlanner(planner_config(scenario), warm_up=warm_up))
    for name in ("rgb_image", "depth_image"):
        builder.Connect(d.GetOutputPort(f"camera.{name}"), selector.GetInputPort(name))
    builder.Connect(heatmap.GetOutputPort("heatmap"), selector.GetInputPort("heatmap"))
    builder.Connect(parser.GetOutputPort("command"), selector.GetInputPort("command"))
    builder.Connect(d.GetOutputPort("camera.X_WC"), selector.GetInputPort("X_WC"))
    builder.Connect(selector.GetOutputPort("selection"), planner.GetInputPort("selection"))
    builder.Connect(selector.GetOutputPort("segmentation"), planner.GetInputPort("segmentation"))
    sup, ctrl, arm = add_arm_control(builder, station, scenario, planner.GetOutputPort("grasp"),
                                     supervisor_config(scenario, max_attempts=scenario.robot.grasp_attempts))
    builder.Connect(sup.GetOutputPort("attempt"), selector.GetInputPort("attempt"))   # look again after a failed try
    return RobotSide(heatmap, parser, selector, planner, sup, ctrl, arm)


def add_simulated_person(builder: DiagramBuilder, station: Station, scenario: Scenario, request: HandoverRequest,
                         view, robot: RobotSide) -> tuple[SimulatedUser, SimulatedHand]:
    """The simulated person as a front end of the robot's side: their gaze on the monitor and their words
    (`SimulatedUser`), and the hand that takes the object (`SimulatedHand`)."""
    from handover_drake.person.participants import PARTICIPANTS, UTTERANCE_S, FixationTargets, GazeSimulator

    truth = next((o for o in view.objects if o.name == request.target), None)
    if truth is None:
        raise ValueError(f"the person's target {request.target!r} is not in the camera's view; in view: "
                         + ", ".join(o.name for o in view.objects))
    image_size = (scenario.camera.width, scenario.camera.height)
    profile = next(p for p in PARTICIPANTS if p.name == request.participant)
    others = np.array([o.centroid for o in view.objects if o.name != truth.name]).reshape(-1, 2)
    gaze = GazeSimulator(profile, monitor_of(scenario), image_size, scenario.user.head_position,
                         FixationTargets(truth.pixels, truth.part_pixels(request.hold_part), others),
                         alpha=scenario.gaze.alpha, rate_hz=scenario.gaze.rate_hz, seed=request.seed,
                         max_frames=int(60 * scenario.gaze.rate_hz))
    user = builder.AddNamedSystem("simulated_user", SimulatedUser(gaze, request.command, UTTERANCE_S))
    builder.Connect(user.GetOutputPort("gaze_direction"), robot.heatmap.GetInputPort("gaze_direction"))
    builder.Connect(user.GetOutputPort("head_position"), robot.heatmap.GetInputPort("head_position"))
    builder.Connect(robot.heatmap.GetOutputPort("pixel_of_interest"), user.GetInputPort("displayed_gaze"))
    builder.Connect(user.GetOutputPort("utterance"), robot.parser.GetInputPort("utterance"))
    hand = add_person_hand(builder, station, scenario, robot.supervisor, request.target, request.hold_part,
                           make_hand_config(scenario, willing=request.willing))
    return user, hand


@dataclass
class LivePerson:
    """A real person's front end: the camera on their face (a webcam or a video of it, `FrameSource`), the
    gaze estimator that reads it and where their words come from (`CommandSource`; `say()` from any
    thread). The simulation does not know what they want: their hand takes whatever the robot presents."""

    frames: object                       # systems.face_camera.FrameSource
    gaze: object                         # perception.face_gaze.GazeEstimatorCore
    command: object                      # systems.command_source.CommandSource
    stop: object = None                  # systems.stop_switch.StopSwitch (None: one is made)
    asynchronous_gaze: bool = False      # the estimator on a worker thread (live cameras at realtime)
    confirm: object = None               # systems.confirm_gate.ConfirmGate: the robot waits for a confirm


@dataclass
class LiveSystems:
    camera: object                       # FaceCamera
    estimator: object                    # GazeEstimator
    command: object                      # CommandSource: `say(text)`
    stop: object                         # StopSwitch: `request(code)`; a lost camera stops by itself


def add_live_person(builder: DiagramBuilder, station: Station, scenario: Scenario, person: LivePerson,
                    robot: RobotSide) -> tuple[LiveSystems, SimulatedHand]:
    """The real person as a front end of the robot's side: `FaceCamera -> GazeEstimator` on the heatmap's
    gaze ports, the `CommandSource` on the parser's utterance, a `StopSwitch` on the supervisor's stop (a
    cancel, Ctrl+C, the camera lost), and a simulated hand that takes the object the robot presents
    (whichever it is) by its usual part."""
    from handover_drake.systems.face_camera import FaceCamera
    from handover_drake.systems.gaze_estimator import GazeEstimator
    from handover_drake.systems.stop_switch import StopSwitch

    camera = builder.AddNamedSystem("face_camera", FaceCamera(person.frames))
    estimator = builder.AddNamedSystem("gaze_estimator", GazeEstimator(person.gaze, 1.0 / scenario.gaze.rate_hz,
                                                                       person.asynchronous_gaze))
    command = builder.AddNamedSystem("command_source", person.command)
    builder.Connect(camera.GetOutputPort("face_image"), estimator.GetInputPort("face_image"))
    builder.Connect(estimator.GetOutputPort("gaze_direction"), robot.heatmap.GetInputPort("gaze_direction"))
    builder.Connect(estimator.GetOutputPort("head_position"), robot.heatmap.GetInputPort("head_position"))
    builder.Connect(command.GetOutputPort("utterance"), robot.parser.GetInputPort("utterance"))
    stop = builder.AddNamedSystem("stop_switch", person.stop if person.stop is not None else StopSwitch())
    builder.Connect(camera.GetOutputPort("camera_lost"), stop.GetInputPort("camera_lost"))
    builder.Connect(stop.GetOutputPort("stop"), robot.supervisor.GetInputPort("stop"))
    if person.confirm is not None:
        gate = builder.AddNamedSystem("confirm_gate", person.confirm)
        builder.Connect(command.GetOutputPort("said_at"), gate.GetInputPort("said_at"))
        builder.Connect(gate.GetOutputPort("wait"), robot.supervisor.GetInputPort("wait"))
    plant = station.plant
    config = make_hand_config(scenario)
    candidates = [hand_model_for(station, scenario, o.name, None, config) for o in station.objects]
    gripper = plant.GetBodyByName("gripper_base", station.gripper).index()
    hand = connect_hand(builder, station, robot.supervisor, SimulatedHand.taking_any(candidates, gripper))
    return LiveSystems(camera, estimator, command, stop), hand


def add_monitor_page(builder: DiagramBuilder, station: Station, scenario: Scenario, robot: RobotSide, sink,
                     period_s: float = 0.1, picture_process: bool | ProcessPictures = False):
    """The monitor page's publisher (`MonitorPublisher`), reading the wrist camera and the robot's side; it
    publishes to `sink` (a `monitor.server.MonitorServer`) and feeds nothing back. `picture_process`: its
    pictures made in a process of its own (`monitor.picture_worker`), from the station's ``plant.state``: True
    starts one now; a `ProcessPictures` is one started ahead (`live --camera` starts it beside the gaze
    worker, so its station is built while MediaPipe loads, not in the simulation's first seconds)."""
    from handover_drake.systems.monitor_publisher import MonitorPublisher

    pictures, plant = None, station.plant
    if picture_process is True:
        from handover_drake.monitor.picture_worker import PictureRecipe, ProcessPictures
        pictures = ProcessPictures(PictureRecipe(scenario))
    elif picture_process:
        pictures = picture_process
    publisher = builder.AddNamedSystem("monitor_publisher", MonitorPublisher(
        sink, intrinsics(scenario), period_s, pictures, (plant.num_positions(), plant.num_velocities())))
    d = station.diagram
    if pictures is not None:
        builder.Connect(d.GetOutputPort("plant.state"), publisher.GetInputPort("plant.state"))
    for source, output, name in ((d, "camera.rgb_image", "rgb_image"), (d, "camera.X_WC", "X_WC"),
                                 (d, "body_poses", "body_poses"),
                                 (robot.heatmap, "heatmap", "heatmap"),
                                 (robot.heatmap, "pixel_of_interest", "pixel_of_interest"),
                                 (robot.selector, "selection", "selection"), (robot.planner, "grasp", "grasp"),
                                 (robot.supervisor, "phase", "phase"), (robot.parser, "command", "command")):
        builder.Connect(source.GetOutputPort(output), publisher.GetInputPort(name))
    return publisher


def build_handover_diagram(scenario: Scenario, request: HandoverRequest | None = None,
                           meshcat: Meshcat | None = None, person: LivePerson | None = None,
                           monitor=None, view=None, warm_up: bool | None = None,
                           station: Station | None = None,
                           picture_process: bool | ProcessPictures = False) -> HandoverDiagram:
    """Station + the robot's side (`add_robot_side`) + a person front end: the simulated person
    (`add_simulated_person`, asking for `request`) or, given `person`, the real one (`add_live_person`;
    then `request` and `target` are None) (+ Meshcat; + the monitor page's publisher to `monitor`, a
    `monitor.server.MonitorServer`; its pictures made in a process of its own with `picture_process`: close
    the `publisher` after the run), wired as docs/ARCHITECTURE.md's table lists. `view`: the scenario's
    `render_view`, where the caller has it already (it chose the request from it), and `station` the scenario's
    station it was rendered on (`build_station`; built here if not given). `warm_up` (`add_robot_side`; default:
    for a live person only)."""
    from handover_drake.person.scene_truth import render_view

    if person is not None and request is not None:
        raise ValueError("a live person asks for themselves: give `person` or `request`, not both")
    station = build_station(scenario, meshcat) if station is None else station
    view = render_view(scenario, station) if view is None else view    # what the monitor shows (the person's truth)
    request = None if person is not None else request or default_request(scenario, view)
    builder = DiagramBuilder()
    builder.AddNamedSystem("station", station.diagram)
    robot = add_robot_side(builder, station, scenario, person is not None if warm_up is None else warm_up)
    if person is None:
        user, hand = add_simulated_person(builder, station, scenario, request, view, robot)
    else:
        user, hand = add_live_person(builder, station, scenario, person, robot)
    loggers = add_motion_loggers(builder, station, robot.supervisor, robot.controller)
    if meshcat is not None:
        from handover_drake.systems.person_visualizer import PersonVisualizer
        visualizer = builder.AddNamedSystem("person_visualizer", PersonVisualizer(meshcat))
        builder.Connect(hand.GetOutputPort("person"), visualizer.GetInputPort("person"))
    publisher = None if monitor is None else add_monitor_page(builder, station, scenario, robot, monitor,
                                                              picture_process=picture_process)
    for name in ("body_poses", "gripper.state", "ur5e.state", "camera.rgb_image"):
        builder.ExportOutput(station.diagram.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("handover")
    return HandoverDiagram(diagram, station, robot.arm, robot.supervisor, robot.controller, hand, loggers,
                           None if request is None else request.target, request, user, robot.heatmap, robot.parser, robot.selector, robot.planner,
                           view, publisher)
