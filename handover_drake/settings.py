"""The robot side's configurations, derived from the Scenario in one place.

`scenario.py` holds what a user sets (YAML); this module turns it into what each part of the robot reads:
the planner's `PlannerConfig`, the supervisor's `SupervisorConfig`, the controller's `PolicyConfig`, the
camera's intrinsics and the closed-form IK. Nothing here is evaluation: the Diagram builders, the
protocols and the tests all take their settings from these functions.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from handover_drake.grasping.planner import PlannerConfig
from handover_drake.perception.gaze import MonitorGeometry
from handover_drake.perception.segmentation import CameraIntrinsics
from handover_drake.rmp.policy import PolicyConfig
from handover_drake.scenario import Scenario, robot_catalog
from handover_drake.supervision import SupervisorConfig


def intrinsics(scenario: Scenario) -> CameraIntrinsics:
    """The wrist camera's pinhole intrinsics (principal point at the image centre)."""
    c = scenario.camera
    return CameraIntrinsics.centred(c.width, c.height, c.fx, c.fy)


def monitor_of(scenario: Scenario) -> MonitorGeometry:
    """The monitor the person looks at, in the user frame (its calibration: the robot knows it too)."""
    m = scenario.monitor
    return MonitorGeometry.from_lists(m.bottom_left, m.width_vector, m.height_vector)


def supervisor_config(scenario: Scenario, **changes) -> SupervisorConfig:
    """The supervisor's settings from the scenario (the hand-over point, the gripper's gain and force),
    with `changes` on top."""
    base = SupervisorConfig(handover_xyz=tuple(scenario.user.handover_xyz),
                            person_xyz=tuple(float(v) for v in scenario.user.person_xyz),
                            base_xyz=tuple(float(v) for v in scenario.robot.base_xyz),
                            finger_kp_n_per_m=scenario.gripper.kp_n_per_m,
                            grip_force_limit_n=scenario.gripper.force_limit_n,
                            squeeze_at_any_opening=scenario.gripper.squeeze_at_any_opening)
    return SupervisorConfig(**{**base.__dict__, **changes})


def policy_config(scenario: Scenario) -> PolicyConfig:
    """The controller's policy for the scenario: its table's top (a level table) is the floor it keeps off."""
    return PolicyConfig(table_height_m=float(scenario.table.center_xyz[2]))


def planner_config(scenario: Scenario) -> PlannerConfig:
    """Algorithm 2's settings for the scenario's robot: its base, observation pose, self-collision check,
    gripper force, backend, and whether a grasp's hand-over pose is reachable (`presentable`)."""
    from pydrake.math import RigidTransform, RotationMatrix

    from handover_drake.arm_model import ArmModel
    from handover_drake.grasping.planner import reach
    from handover_drake.station import robot_base_pose
    from handover_drake.supervision import presented_pose

    X_W_base = (robot_base_pose(scenario) @ RigidTransform(RotationMatrix.MakeZRotation(np.pi))).GetAsMatrix4()
    arm = ArmModel.for_scenario(scenario)
    supervision = supervisor_config(scenario)
    z_mount = float(X_W_base[2, 3])
    reaching = PlannerConfig(X_W_base=X_W_base, q_reference=np.asarray(scenario.robot.observation_q, float),
                             accept_q=lambda Q: arm.free_and_above_many(Q, z_mount),
                             arm_gaps=arm.obstacle_gaps_many,
                             grip_force_limit_n=scenario.gripper.force_limit_n, backend=scenario.planner.backend,
                             chords=scenario.planner.chords,
                             catalog=robot_catalog(scenario) if scenario.catalogs else None)

    def presentable(X_WG, q, p_W_person_part):
        return presented_pose(X_WG, q, p_W_person_part, lambda X, q_near: reach(X, reaching, q_near), supervision,
                              route).from_lift
    route = make_route(scenario, reaching)
    return dataclasses.replace(reaching, presentable=presentable)


def make_ik(scenario: Scenario, config=None):
    """(X_WG, q_reference) -> q or None: closed-form IK of the grasp frame within the joint limits (the
    robot of `config`, default `planner_config(scenario)`)."""
    from handover_drake.grasping.planner import reach
    config = config or planner_config(scenario)
    return lambda X_WG, q_reference: reach(X_WG, config, q_reference)


def make_route(scenario: Scenario, config=None):
    """(q_from, q_to) -> q or None: the turn of q_to (each joint by 0 or 2 pi) whose straight joint route
    from q_from keeps the arm clear of itself and above its mount (`reachability.free_route_turn`; the
    robot of `config`, default `planner_config(scenario)`)."""
    from handover_drake.grasping.planner import free_route_turn
    accept = (config or planner_config(scenario)).accept_q
    return lambda q_from, q_to: free_route_turn(q_from, q_to, accept)
