"""The handover Diagram (paper, Algorithm 3): the station and the LeafSystems, wired.

`build_motion_diagram` wires the motion half: station + `HandoverSupervisor` +
`RmpController` + `SimulatedHand`, with the grasp from a source port (a fixed
`GraspResult`, e.g. the stability protocol or a test). Loggers record the arm state,
gripper width, phase and clearances for the motion report (`evaluation/motion.py`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from handover_drake.arm_model import ArmModel
from handover_drake.evaluation.hand import HandConfig, HandModel
from handover_drake.messages import GraspResult
from handover_drake.models.catalog import load_catalog
from handover_drake.rmp.policy import HandoverPolicy, PolicyConfig
from handover_drake.scenario import Scenario
from handover_drake.station import Station, build_station
from handover_drake.supervision import HandoverSupervisor as SupervisorCore
from handover_drake.supervision import SupervisorConfig
from handover_drake.systems.handover_supervisor import HandoverSupervisor
from handover_drake.systems.ports import constant_source
from handover_drake.systems.rmp_controller import RmpController
from handover_drake.systems.simulated_hand import SimulatedHand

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
    cls = load_catalog().get(placed.class_name)
    info = cls.parts.get(part or cls.standard_part) or next(iter(cls.parts.values()))
    return 0.5 * (np.array(info.aabb_min) + np.array(info.aabb_max)) * placed.scale


def supervisor_config(scenario: Scenario, **changes) -> SupervisorConfig:
    base = SupervisorConfig(handover_xyz=tuple(scenario.user.handover_xyz))
    return SupervisorConfig(**{**base.__dict__, **changes})


def make_ik(scenario: Scenario):
    """(X_WG, q_reference) -> q or None: closed-form IK of the grasp frame within the joint limits."""
    from handover_drake.evaluation.grasp_protocol import planner_config
    from handover_drake.grasping.planner import X_tool0_G
    from handover_drake.grasping.ur5e_ik import PLANNING_LIMITS, closest_solution
    config = planner_config(scenario)
    X_base_W = np.linalg.inv(config.X_W_base)
    X_G_tool0 = np.linalg.inv(X_tool0_G())
    return lambda X_WG, q_reference: closest_solution(X_base_W @ X_WG @ X_G_tool0, q_reference, PLANNING_LIMITS,
                                                      config.accept_q)


def add_motion(builder: DiagramBuilder, station: Station, scenario: Scenario, grasp_port,
               target: str | None = None, person_part: str | None = None,
               hand_config: HandConfig | None = None, supervisor: SupervisorConfig | None = None,
               policy: PolicyConfig | None = None) -> tuple[HandoverSupervisor, RmpController, SimulatedHand | None,
                                                            ArmModel]:
    """Supervisor, RMP controller and (with a target) the person's hand, wired to the station."""
    arm = ArmModel.for_scenario(scenario)
    q0 = np.asarray(scenario.robot.observation_q, float)
    core = SupervisorCore(arm.grasp_pose(q0), q0, supervisor or supervisor_config(scenario), make_ik(scenario))
    sup = builder.AddNamedSystem("handover_supervisor", HandoverSupervisor(core, arm))
    ctrl = builder.AddNamedSystem("rmp_controller", RmpController(
        arm, HandoverPolicy(arm.lower, arm.upper, policy or PolicyConfig(), posture_q=q0)))
    d = station.diagram
    builder.Connect(d.GetOutputPort("ur5e.state"), ctrl.GetInputPort("ur5e.state"))
    builder.Connect(sup.GetOutputPort("X_WG_desired"), ctrl.GetInputPort("X_WG_desired"))
    builder.Connect(sup.GetOutputPort("obstacles"), ctrl.GetInputPort("obstacles"))
    builder.Connect(sup.GetOutputPort("q_desired"), ctrl.GetInputPort("q_desired"))
    builder.Connect(ctrl.GetOutputPort("ur5e.actuation"), d.GetInputPort("ur5e.actuation"))
    builder.Connect(sup.GetOutputPort("gripper.command"), d.GetInputPort("gripper.command"))
    builder.Connect(d.GetOutputPort("ur5e.state"), sup.GetInputPort("ur5e.state"))
    builder.Connect(d.GetOutputPort("gripper.state"), sup.GetInputPort("gripper.state"))
    builder.Connect(grasp_port, sup.GetInputPort("grasp"))
    hand = None
    if target is not None:
        plant = station.plant
        body = plant.GetBodyByName("body", plant.GetModelInstanceByName(target))
        placed = next(o for o in station.objects if o.name == target)
        cls = load_catalog().get(placed.class_name)
        size = float(np.max(np.asarray(cls.aabb_max) - np.asarray(cls.aabb_min))) * placed.scale
        model = HandModel(hand_config or HandConfig(), hold_point(station, target, person_part),
                          cls.mass_at(placed.scale), size)
        hand = builder.AddNamedSystem("simulated_hand", SimulatedHand(model, body.index()))
        builder.Connect(d.GetOutputPort("body_poses"), hand.GetInputPort("body_poses"))
        builder.Connect(d.GetOutputPort("body_spatial_velocities"), hand.GetInputPort("body_spatial_velocities"))
        builder.Connect(d.GetOutputPort("gripper.state"), hand.GetInputPort("gripper.state"))
        builder.Connect(hand.GetOutputPort("applied_spatial_force"), d.GetInputPort("applied_spatial_force"))
        builder.Connect(hand.GetOutputPort("hand_pose"), sup.GetInputPort("hand_pose"))
        builder.Connect(hand.GetOutputPort("person"), sup.GetInputPort("person"))
    return sup, ctrl, hand, arm


def add_motion_loggers(builder: DiagramBuilder, station: Station, sup, ctrl) -> dict:
    d = station.diagram
    return {"state": LogVectorOutput(d.GetOutputPort("ur5e.state"), builder, LOG_PERIOD_S),
            "gripper": LogVectorOutput(d.GetOutputPort("gripper.state"), builder, LOG_PERIOD_S),
            "phase": LogVectorOutput(sup.GetOutputPort("phase"), builder, LOG_PERIOD_S),
            "clearance": LogVectorOutput(ctrl.GetOutputPort("clearance"), builder, LOG_PERIOD_S)}


def build_motion_diagram(scenario: Scenario, grasp: GraspResult, target: str | None = None,
                         person_part: str | None = None, hand_config: HandConfig | None = None,
                         supervisor: SupervisorConfig | None = None, meshcat: Meshcat | None = None) -> MotionDiagram:
    """Station + supervisor + RMP controller (+ the person's hand), driven by a fixed grasp."""
    builder = DiagramBuilder()
    station = build_station(scenario, meshcat)
    builder.AddNamedSystem("station", station.diagram)
    source = builder.AddSystem(constant_source(grasp, "grasp_source"))
    sup, ctrl, hand, arm = add_motion(builder, station, scenario, source.get_output_port(), target, person_part,
                                      hand_config, supervisor)
    loggers = add_motion_loggers(builder, station, sup, ctrl)
    for name in ("body_poses", "gripper.state", "ur5e.state"):
        builder.ExportOutput(station.diagram.GetOutputPort(name), name)
    diagram = builder.Build()
    diagram.set_name("handover_motion")
    return MotionDiagram(diagram, station, arm, sup, ctrl, hand, loggers, target)
