"""The RMP controller on the UR5e: Jacobians from the plant, reaching, limits, table clearance."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from handover_drake.arm_model import ArmModel
from handover_drake.rmp.leaves import rotation_error
from handover_drake.rmp.policy import HandoverPolicy
from handover_drake.scenario import ObjectPlacement
from handover_drake.station import build_station
from handover_drake.systems.ports import constant_source
from handover_drake.systems.rmp_controller import RmpController


@pytest.fixture(scope="module")
def scenario(default_scenario):
    return dataclasses.replace(default_scenario, objects=[ObjectPlacement("cup", xy=[0.2, 0.2])]).validate()


@pytest.fixture(scope="module")
def arm(scenario):
    return ArmModel.for_scenario(scenario)


def test_jacobian_and_bias_agree_with_the_motion_of_the_grasp_frame(arm, scenario):
    """Checked against finite differences here, in the test; the controller never differentiates numerically."""
    q = np.asarray(scenario.robot.observation_q) + 0.1
    v = np.array([0.3, -0.2, 0.4, 0.1, -0.3, 0.2])
    vdot = np.array([0.5, 0.2, -0.3, 0.1, 0.4, -0.2])
    dt = 1e-6
    p = [arm.grasp_pose(q + k * v * dt + 0.5 * (k * dt) ** 2 * vdot)[:3, 3] for k in (-1, 0, 1)]
    snapshot = arm.snapshot(q, v)
    assert np.allclose(snapshot.V_WG[3:], (p[2] - p[0]) / (2 * dt), atol=1e-6)
    accel = snapshot.J_G[3:] @ vdot + snapshot.bias_G[3:]
    assert np.allclose(accel, (p[2] - 2 * p[1] + p[0]) / dt ** 2, atol=2e-3)


def test_the_compiled_kinematics_give_the_plants_poses_jacobians_and_biases_for_the_frame_and_every_sphere(arm):
    rng = np.random.default_rng(0)
    worst = 0.0
    for trial in range(60):
        q, v = rng.uniform(-3.0, 3.0, 6), rng.normal(0.0, 1.0, 6)
        opening = None if trial % 3 == 0 else rng.uniform(0.0, 0.1)
        plant, compiled = arm.snapshot_from_plant(q, v, opening), arm.snapshot(q, v, opening)
        for name in ("X_WG", "V_WG", "J_G", "bias_G"):
            worst = max(worst, float(np.abs(getattr(plant, name) - getattr(compiled, name)).max()))
        for name in ("p_W", "v_W", "J", "bias"):
            worst = max(worst, float(np.abs(getattr(plant.points, name) - getattr(compiled.points, name)).max()))
        assert np.array_equal(plant.points.p_G, compiled.points.p_G, equal_nan=True)
    assert worst < 1e-12


def reach(scenario, arm, X_WD, seconds=5.0):
    builder = DiagramBuilder()
    station = build_station(scenario)
    builder.AddSystem(station.diagram)
    q0 = np.asarray(scenario.robot.observation_q)
    policy = HandoverPolicy(arm.lower, arm.upper, posture_q=q0)
    controller = builder.AddSystem(RmpController(arm, policy))
    from pydrake.math import RigidTransform
    goal = builder.AddSystem(constant_source(RigidTransform(X_WD)))
    width = builder.AddSystem(ConstantVectorSource([0.085]))
    d = station.diagram
    builder.Connect(d.GetOutputPort("ur5e.state"), controller.GetInputPort("ur5e.state"))
    builder.Connect(goal.get_output_port(), controller.GetInputPort("X_WG_desired"))
    builder.Connect(controller.GetOutputPort("ur5e.actuation"), d.GetInputPort("ur5e.actuation"))
    builder.Connect(width.get_output_port(), d.GetInputPort("gripper.command"))
    log = LogVectorOutput(d.GetOutputPort("ur5e.state"), builder, 0.01)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(seconds)
    data = log.FindLog(simulator.get_context()).data()
    return data, policy


def test_the_arm_reaches_a_pose_within_5_mm_and_3_degrees_and_stops_within_its_limits(scenario, arm):
    q0 = np.asarray(scenario.robot.observation_q)
    X_WD = arm.grasp_pose(q0)
    X_WD[:3, 3] += [0.1, 0.15, -0.35]
    c, s = np.cos(0.4), np.sin(0.4)
    X_WD[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ X_WD[:3, :3]      # and turn 23 degrees
    data, policy = reach(scenario, arm, X_WD)
    X = arm.grasp_pose(data[:6, -1])
    assert np.linalg.norm(X[:3, 3] - X_WD[:3, 3]) < 0.005
    assert np.degrees(np.linalg.norm(rotation_error(X_WD[:3, :3], X[:3, :3]))) < 3.0
    assert np.abs(data[6:, -1]).max() < 0.01                                  # stopped
    assert np.abs(data[6:]).max() <= policy.cap.max() * 1.02                  # velocity cap held
    assert np.all(data[:6] >= arm.lower[:, None]) and np.all(data[:6] <= arm.upper[:, None])


def test_a_diagram_steps_the_controller_with_the_one_compiled_step_its_warm_up_loads(scenario, arm):
    # numba keeps a specialisation per argument type, and a read-only array (Drake's discrete state views)
    # is another type than a writable one: the Diagram's reads had loaded a second step at its first step.
    from handover_drake.rmp import controller_step

    controller_step.warm_up()
    loaded = set(controller_step.step.signatures)
    data, _ = reach(scenario, arm, arm.grasp_pose(np.asarray(scenario.robot.observation_q)), seconds=0.05)
    assert data.shape[1] >= 5                                       # it ran: 50 ms of 500 Hz steps, logged at 100 Hz
    assert set(controller_step.step.signatures) == loaded


def test_the_arm_keeps_clear_of_the_table_when_the_goal_is_through_it(scenario, arm):
    """A goal 10 cm under the table top, straight below the gripper: the arm stops above the table."""
    q0 = np.asarray(scenario.robot.observation_q)
    policy = HandoverPolicy(arm.lower, arm.upper, posture_q=q0)
    X_WD = arm.grasp_pose(q0)
    X_WD[:3, 3] = [0.45, 0.0, -0.10]
    q, v = q0.copy(), np.zeros(6)
    lowest = np.inf
    for _ in range(2500):                              # 5 s of the policy integrated on its own
        out = policy(arm.snapshot(q, v), X_WD)
        v = v + out.qdd * 0.002
        q = q + v * 0.002
        lowest = min(lowest, out.clearance_m["table"])
    points = arm.snapshot(q, v).points
    assert lowest > -0.003                              # no robot sphere went into the table
    assert points.p_W[-1, 2] > -0.003                   # nor the point between the pads
    assert np.abs(v).max() < 0.05                       # and it came to rest there


def test_the_finger_spheres_follow_the_opening(arm, scenario):
    # Opened for a narrow grasp (3 cm), the fingers pass a neighbour the fully open ones would touch:
    # the controller reads gripper.state, so its spheres (and the clearance it reports) are where the
    # fingers are.
    from handover_drake.messages import Obstacle
    q = np.asarray(scenario.robot.observation_q, float)
    x = np.concatenate([q, np.zeros(6)])
    X_WG = arm.grasp_pose(q)
    beside = Obstacle(X_WG[:3, 3] + X_WG[:3, :3] @ [0.07, 0.0, -0.02], 0.01, "object", "neighbour")
    controller = RmpController(arm, HandoverPolicy(arm.lower, arm.upper, posture_q=q))
    X_far = X_WG.copy()
    X_far[:3, 3] += [0.0, 0.0, 0.2]                 # a goal away from it: the neighbour is avoided
    open_clearance = controller.torques(x, X_far, (beside,))[1]["object"]
    narrow_clearance = controller.torques(x, X_far, (beside,), opening_m=0.03)[1]["object"]
    assert open_clearance == pytest.approx(0.07 - 0.055 - 0.02 - 0.01, abs=1e-6)     # touching: -1.5 cm
    assert narrow_clearance == pytest.approx(0.07 - 0.0275 - 0.02 - 0.01, abs=1e-6)  # 1.25 cm clear
    snapshot = arm.snapshot(q, np.zeros(6), 0.03)
    fingers = snapshot.points.p_G[[k for k, name in enumerate(snapshot.points.names) if "grasp_frame" in name]]
    assert np.allclose(np.sort(np.abs(fingers[:, 0])), [0.0, 0.0, 0.0275, 0.0275, 0.035, 0.035])   # housing at 3.5


def test_on_a_raised_table_the_controller_keeps_off_its_top_not_the_floor(default_scenario):
    # The policy's floor was 0 whatever the scenario's table: on a table 10 cm up, the arm could be pulled
    # 10 cm into it before the table leaf pushed back. The motion diagram takes the height from the table.
    from handover_drake.diagram import build_motion_diagram
    from handover_drake.messages import GraspResult
    from handover_drake.systems.rmp_controller import CLEARANCE_KINDS

    table_clearance = {}
    for height in (0.0, 0.1):
        table = dataclasses.replace(default_scenario.table, center_xyz=[*default_scenario.table.center_xyz[:2], height])
        scenario = dataclasses.replace(default_scenario, table=table,
                                       objects=[ObjectPlacement("cup", xy=[0.2, 0.2])]).validate()
        motion = build_motion_diagram(scenario, GraspResult(False, "nothing to grasp"))
        simulator = Simulator(motion.diagram)
        simulator.AdvanceTo(0.05)
        clearance = motion.controller.GetOutputPort("clearance").Eval(
            motion.controller.GetMyContextFromRoot(simulator.get_context()))
        table_clearance[height] = float(clearance[CLEARANCE_KINDS.index("table")])
    assert table_clearance[0.0] - table_clearance[0.1] == pytest.approx(0.1, abs=0.005)


def test_a_route_that_asks_for_more_than_the_speed_cap_is_held_to_it_through_the_jerk_limit(arm, scenario):
    # The safety net bounded the acceleration toward the cap by a horizon alone; the jerk-limited command
    # then needed a / J to unwind it and a joint ran up to a^2 / 2J (0.2 rad/s) past the cap (2.21 rad/s
    # in a handover pushed by the person's avoidance). An over-eager route attractor asks for more than
    # the cap; the commanded motion, integrated on its own, stays under it.
    from handover_drake.rmp.leaves import GoalAttractor
    from handover_drake.rmp.policy import PolicyConfig
    q0 = np.asarray(scenario.robot.observation_q, float)
    eager = dataclasses.replace(PolicyConfig(), configuration=GoalAttractor(gain=100.0, damping=2.0,
                                                                            softness_m=0.3, weight=10.0))
    controller = RmpController(arm, HandoverPolicy(arm.lower, arm.upper, eager, posture_q=q0))
    q_goal = q0.copy()
    q_goal[5] += 3.0                                   # half a turn of the last wrist joint
    X_WD = arm.grasp_pose(q_goal)
    q, v, qdd, peak = q0.copy(), np.zeros(6), None, 0.0
    for _ in range(500):                               # 1 s at the controller's 500 Hz
        qdd = controller.torques(np.concatenate([q, v]), X_WD, q_goal=q_goal, last_qdd=qdd)[3]
        v = v + qdd * 0.002
        q = q + v * 0.002
        peak = max(peak, float(np.abs(v).max()))
    cap = controller.policy.cap.max()
    assert peak > 0.95 * cap                           # it did run at the cap ...
    assert peak <= 1.01 * cap                          # ... and not past it


def test_the_compiled_tree_resolves_what_the_numpy_reference_does_with_obstacles_routes_and_half_turns(arm, scenario):
    from handover_drake.messages import Obstacle

    q0 = np.asarray(scenario.robot.observation_q, float)
    policy = HandoverPolicy(arm.lower, arm.upper, posture_q=q0)
    rng = np.random.default_rng(1)
    worst, half_turns = 0.0, 0
    for trial in range(120):
        q, v = q0 + rng.normal(0, 0.5, 6), rng.normal(0, 0.8, 6)
        snapshot = arm.snapshot(q, v, rng.uniform(0.0, 0.085))
        X_WD = arm.grasp_pose(q0 + rng.normal(0, 0.3, 6))
        if trial % 3 == 0:                               # near the goal: the corridor, the lowered floor
            X_WD[:3, 3] = snapshot.X_WG[:3, 3] + rng.normal(0, 0.05, 3)
        if trial % 10 == 0:                              # a goal half a turn (less 1e-4 rad) about the approach
            c, s = np.cos(np.pi - 1e-4), np.sin(np.pi - 1e-4)
            X_WD[:3, :3] = snapshot.X_WG[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            half_turns += 1
        obstacles = tuple(Obstacle(snapshot.points.p_W[rng.integers(0, 15)] + rng.normal(0, 0.08, 3),
                                   rng.uniform(0.01, 0.1), "person" if rng.random() < 0.3 else "object")
                          for _ in range(rng.integers(0, 12)))
        route = None if trial % 4 == 0 else q + rng.normal(0, 0.3, 6)
        bias = rng.normal(0, 1, 6) if trial % 2 else None
        numpy_tree, compiled = policy.reference(snapshot, X_WD, obstacles, route, bias), \
            policy(snapshot, X_WD, obstacles, route, bias)
        worst = max(worst, float(np.max(np.abs(numpy_tree.qdd - compiled.qdd)) / (1 + np.max(np.abs(numpy_tree.qdd)))))
        for kind, gap in numpy_tree.clearance_m.items():
            assert compiled.clearance_m[kind] == pytest.approx(gap, abs=1e-12), kind
    assert half_turns == 12 and worst < 1e-10


def test_the_compiled_step_gives_what_the_python_step_gives_with_the_payload_observer_and_the_fingers(arm, scenario):
    from handover_drake.messages import Obstacle

    q0 = np.asarray(scenario.robot.observation_q, float)
    controller = RmpController(arm, HandoverPolicy(arm.lower, arm.upper, posture_q=q0))
    rng = np.random.default_rng(2)
    worst, observed = 0.0, 0
    for trial in range(80):
        q, v = q0 + rng.normal(0, 0.5, 6), rng.normal(0, 0.8, 6)
        X_WD = arm.grasp_pose(q0 + rng.normal(0, 0.3, 6))
        obstacles = tuple(Obstacle(arm.grasp_pose(q)[:3, 3] + rng.normal(0, 0.1, 3), 0.05,
                                   "person" if rng.random() < 0.3 else "object") for _ in range(rng.integers(0, 8)))
        integral = np.concatenate([rng.normal(0, 0.01, 6), X_WD[:3, 3] if trial % 2 else np.zeros(3), np.zeros(3)])
        observer = np.full(9, np.nan) if trial % 5 == 0 else np.concatenate([v + rng.normal(0, 0.01, 6),
                                                                              rng.uniform(0, 0.5, 3)])
        observed += trial % 5 != 0
        args = (np.concatenate([q, v]), X_WD, obstacles, None if trial % 3 == 0 else q + rng.normal(0, 0.2, 6),
                integral, rng.normal(0, 2, 6), observer, None if trial % 4 == 0 else rng.uniform(0, 0.085))
        python, compiled = controller.torques(*args), controller.step(*args)
        assert compiled[1] == pytest.approx(python[1], abs=1e-12)
        for k in (0, 2, 3, 4):
            worst = max(worst, float(np.abs(python[k] - compiled[k]).max() / (1 + np.abs(python[k]).max())))
    assert observed == 64 and worst < 1e-12
