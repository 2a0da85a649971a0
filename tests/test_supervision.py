"""The handover supervisor's phases (pure core) on scripted runs, and the simulated hand."""

import dataclasses

import numpy as np

from handover_drake.messages import Grasp, GraspResult
from handover_drake.person.hand import HandConfig, HandModel, state_from_vector, state_to_vector
from handover_drake.supervision import HandoverSequence, SupervisorConfig, Waypoint, clear_of_person, handover_pose

X_OBSERVE = np.eye(4)
X_OBSERVE[:3, :3] = np.diag([1.0, -1.0, -1.0])       # pointing down
X_OBSERVE[:3, 3] = [0.45, 0.0, 0.6]


def a_grasp(x=0.45, y=0.05, z=0.03) -> GraspResult:
    X = X_OBSERVE.copy()
    X[:3, 3] = [x, y, z]
    g = Grasp(X, 0.05, X[:3, 3], X[:3, 2], X[:3, 0], 1.0)
    return GraspResult(True, "test", g, runners_up=(g,), person_point_W=np.array([x + 0.05, y, z]))


def run(grasp, width_of, pull_at_s=None, steps=4000, dt=0.01, drop_at_s=None, stuck_G=None, drop_in="transport",
        config=None, drop_tries=None):
    """A perfect arm (it is where it is told; `stuck_G`: stopped this far short of the final approach's
    set-point, in the grasp frame) and a scripted gripper and person. `grasp` may be a function of the
    try (perception's plan for it); `drop_tries`: the tries the object drops on (None: every one)."""
    core = HandoverSequence(X_OBSERVE, np.zeros(6), config or SupervisorConfig(patience_s=5.0))
    s = core.initial_state()
    plan_for = grasp if callable(grasp) else (lambda attempt: grasp)
    phases = [s.phase]
    for k in range(steps):
        t = k * dt
        X_WG = s.X_WD.copy()
        if stuck_G is not None and s.phase == "approach" and s.waypoint == 1:
            X_WG[:3, 3] -= X_WG[:3, :3] @ np.asarray(stuck_G)
        if pull_at_s is not None and s.phase == "present" and t - s.since_s > pull_at_s:
            X_WG[:3, 3] += [0.0, 0.02, 0.0]                 # the person pulls 2 cm
        width = width_of(s, t)
        if (drop_at_s is not None and s.phase == drop_in and t - s.since_s > drop_at_s
                and (drop_tries is None or s.attempt in drop_tries)):
            width = 0.0
        grasp = plan_for(s.attempt)
        s = core.step(s, t, np.zeros(6), X_WG, 0.0, width, grasp, grasp.person_point_W if grasp else None)
        if s.phase != phases[-1]:
            phases.append(s.phase)
        if s.phase in ("done", "failed"):
            break
    return phases, s


def holding(s, t):
    return 0.085 if s.width_command_m > 0.08 else 0.03     # closes on a 3 cm object


def test_a_handover_runs_through_every_phase():
    phases, s = run(a_grasp(), holding, pull_at_s=1.0)
    assert phases == ["observe", "approach", "grasp", "lift", "transport", "present", "release", "retreat", "done"]
    assert s.reason == "" and np.isclose(s.grasp_width_m, 0.03)


def test_a_person_who_never_takes_the_object_gets_it_put_back():
    phases, s = run(a_grasp(), holding, pull_at_s=None)
    assert phases[-5:] == ["present", "approach", "release", "retreat", "failed"]
    assert "did not take the object" in s.reason
    assert np.allclose(s.X_WD, X_OBSERVE)                  # back home, the object on the table


def test_a_dropped_object_is_reported_and_the_arm_backs_off():
    phases, s = run(a_grasp(), holding, drop_at_s=0.0)
    assert phases[-3:] == ["transport", "retreat", "failed"]
    assert "slipped or dropped during transport" in s.reason and s.width_command_m > 0.08


def test_a_dropped_object_is_looked_at_again_and_handed_over_on_the_second_try():
    config = SupervisorConfig(patience_s=5.0, max_attempts=2)
    looked = []

    def perception(attempt):                 # a plan arrives for each try the supervisor asks for
        looked.append(attempt)
        return dataclasses.replace(a_grasp(), attempt=attempt)
    phases, s = run(perception, holding, pull_at_s=1.0, drop_at_s=0.0, drop_in="lift", config=config, drop_tries={0})
    assert phases == ["observe", "approach", "grasp", "lift", "retreat", "observe", "approach", "grasp", "lift",
                      "transport", "present", "release", "retreat", "done"]
    assert s.attempt == 1 and s.reason == "" and "try 1: the object slipped or dropped during lift" in s.notes[0]
    # It waits at the observation pose for the second try's plan; a stale plan for the first is not it.
    phases, s = run(a_grasp(), holding, drop_at_s=0.0, drop_in="lift", config=config, steps=3000)
    assert phases[-2:] == ["retreat", "observe"] and s.attempt == 1 and np.allclose(s.X_WD, X_OBSERVE)
    # Out of tries, the second drop ends it.
    phases, s = run(perception, holding, drop_at_s=0.0, drop_in="lift", config=config)
    assert phases[-2:] == ["retreat", "failed"] and "slipped or dropped during lift" in s.reason and s.attempt == 1


def test_an_object_the_person_did_not_take_is_put_back_not_tried_again():
    config = SupervisorConfig(patience_s=5.0, max_attempts=3)
    phases, s = run(lambda attempt: dataclasses.replace(a_grasp(), attempt=attempt), holding, config=config)
    assert phases.count("lift") == 1 and phases[-1] == "failed" and "did not take the object" in s.reason


def test_a_blocked_way_to_the_last_pre_grasp_rises_over_it_and_comes_down():
    """The arm stuck on a tall neighbour short of the pre-grasp: up and over it, then straight down."""
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig())
    grasp = a_grasp()
    grasp = dataclasses.replace(grasp, runners_up=())        # one grasp: nothing else to try
    s = core.initial_state()
    s = core.step(s, 0.0, np.zeros(6), X_OBSERVE, 0.0, 0.085, grasp, grasp.person_point_W)
    pre = s.X_WD.copy()
    stuck = pre.copy()
    stuck[:3, 3] += [0.0, -0.03, 0.0]                        # 3 cm short of it, not moving
    t = 0.0
    while s.waypoint == 0 and t < 5.0:
        t += 0.01
        s = core.step(s, t, np.zeros(6), stuck, 0.0, 0.085, grasp, grasp.person_point_W)
    assert s.phase == "approach" and s.waypoint == 3 and s.detoured
    assert np.allclose(s.X_WD[:3, 3], pre[:3, 3] + [0.0, 0.0, 0.15]) and "approached from above" in s.notes[-1]
    s = core.step(s, t + 0.01, np.zeros(6), s.X_WD.copy(), 0.0, 0.085, grasp, grasp.person_point_W)
    assert s.waypoint == 0 and np.allclose(s.X_WD, pre)     # over it: down onto the pre-grasp
    t += 0.02
    while t < 20.0 and s.phase == "approach":               # stuck again: no second detour; it times out
        t += 0.01
        s = core.step(s, t, np.zeros(6), stuck, 0.0, 0.085, grasp, grasp.person_point_W)
    assert s.phase in ("retreat", "failed") and "could not reach the approach pose" in s.reason


def test_the_next_grasp_is_approached_from_the_observation_pose_not_across_the_object():
    """A pre-grasp not reached, or a grasp blocked and backed out of: back to the observation pose, then the
    next pre-grasp (on the object's other side: a straight line there would cross the object)."""
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig())
    other = a_grasp(y=-0.05).grasp
    other = dataclasses.replace(other, X_WG=other.X_WG @ np.diag([-1.0, -1.0, 1.0, 1.0]))   # turned half round
    grasp = dataclasses.replace(a_grasp(), runners_up=(other,))
    s = core.initial_state()
    s = core.step(s, 0.0, np.zeros(6), X_OBSERVE, 0.0, 0.085, grasp, grasp.person_point_W)
    stuck = s.X_WD.copy()
    stuck[:3, 3] += [0.0, 0.04, 0.0]                         # 4 cm short of the first pre-grasp, not moving
    t = 0.0
    while s.waypoint == Waypoint.PREGRASP and t < 5.0:
        t += 0.01
        s = core.step(s, t, np.zeros(6), stuck, 0.0, 0.085, grasp, grasp.person_point_W)
    assert s.notes[-1] == "pre-grasp 1 not reached" and s.waypoint == Waypoint.HOME and np.allclose(s.X_WD, X_OBSERVE)
    assert s.grasp_index == 0 and 1.5 < t < 1.7            # the stall's 1.5 s, then home
    s = core.step(s, t + 0.01, np.zeros(6), stuck, 0.0, 0.085, grasp, grasp.person_point_W)
    assert s.waypoint == Waypoint.HOME                       # not there yet: still heading home
    s = core.step(s, t + 0.02, np.zeros(6), X_OBSERVE, 0.0, 0.085, grasp, grasp.person_point_W)
    pre_other = other.X_WG.copy()
    pre_other[:3, 3] -= 0.1 * other.X_WG[:3, 2]
    assert s.grasp_index == 1 and s.waypoint == Waypoint.PREGRASP and np.allclose(s.X_WD, pre_other)
    # Blocked 1.5 cm beside the grasp itself: out to its pre-grasp, home, then the next one.
    s, route = core.initial_state(), []
    for k in range(1500):
        X_WG = s.X_WD.copy()
        if s.phase == "approach" and s.waypoint == Waypoint.GRASP and s.grasp_index == 0:
            X_WG[:3, 3] -= X_WG[:3, :3] @ np.array([0.015, 0.0, 0.0])
        s = core.step(s, k * 0.01, np.zeros(6), X_WG, 0.0, 0.085, grasp, grasp.person_point_W)
        if s.phase == "approach" and (s.grasp_index, s.waypoint) not in route:
            route.append((s.grasp_index, s.waypoint))
    W = Waypoint
    assert route[:5] == [(0, W.PREGRASP), (0, W.GRASP), (0, W.BACK_OUT), (0, W.HOME), (1, W.PREGRASP)]
    assert s.notes[0] == "grasp 1 blocked 1.5 cm short"


def test_a_way_home_that_times_out_moves_on_to_the_next_grasp_not_home_again():
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig())
    grasp = dataclasses.replace(a_grasp(), runners_up=(a_grasp(y=-0.05).grasp,))
    s = core.initial_state()
    s = core.step(s, 0.0, np.zeros(6), X_OBSERVE, 0.0, 0.085, grasp, grasp.person_point_W)
    s = core._next_grasp(s, 0.0, "pre-grasp 1 not reached")
    stuck = s.X_WD.copy()
    stuck[:3, 3] += [0.0, 0.1, 0.0]                          # never home: held 10 cm off the observation pose
    t = 0.0
    while s.waypoint == Waypoint.HOME and t < 30.0:
        t += 0.05
        s = core.step(s, t, np.zeros(6), stuck, 0.0, 0.085, grasp, grasp.person_point_W)
    assert 10.0 < t < 10.2 and s.grasp_index == 1 and s.waypoint == Waypoint.PREGRASP
    assert s.notes[-1] == "grasp 1: approach timed out"


def test_an_object_turning_in_the_fingers_at_the_handover_pose_is_let_go_to_the_person():
    phases, s = run(a_grasp(), holding, drop_at_s=0.5, drop_in="present")
    assert phases[-4:] == ["present", "release", "retreat", "done"]
    assert any("opened for the person" in note for note in s.notes)


def test_a_missed_grasp_is_a_failure_not_a_lift():
    phases, s = run(a_grasp(), lambda s, t: 0.085 if s.width_command_m > 0.08 else 0.0)
    assert "lift" not in phases and "closed on nothing" in s.reason


def test_a_grasp_that_closed_on_nothing_looks_again_before_the_plans_other_grasps():
    # The object is not where the plan had it: with a try left the arm looks again at once (a new plan),
    # not down onto the runner-up aimed at the same place; on the last try the runner-up is still tried.
    missed_first = lambda s, t: 0.085 if s.width_command_m > 0.08 else (0.0 if s.grasp_index == 0 else 0.03)
    two = dataclasses.replace(a_grasp(), runners_up=(a_grasp(y=0.08).grasp,))
    config = SupervisorConfig(patience_s=5.0, max_attempts=2)
    looked = []

    def perception(attempt):
        looked.append(attempt)
        return dataclasses.replace(two, attempt=attempt)
    phases, s = run(perception, missed_first, pull_at_s=1.0, config=config)
    assert phases[:6] == ["observe", "approach", "grasp", "retreat", "observe", "approach"]
    assert "try 1: the gripper closed on nothing" in s.notes[1] and 1 in looked
    phases, s = run(two, missed_first, pull_at_s=1.0, config=SupervisorConfig(patience_s=5.0))   # one try
    assert phases[:5] == ["observe", "approach", "grasp", "approach", "grasp"] and phases[-1] == "done"
    assert s.notes[0] == "grasp 1 closed on nothing" and s.grasp_index == 1


def test_no_grasp_ends_at_once_with_the_reason_and_the_arm_still():
    result = GraspResult(False, "no object to grasp: no 'teapot' on the table")
    phases, s = run(result, holding)
    assert phases == ["observe", "failed"] and "teapot" in s.reason and np.allclose(s.X_WD, X_OBSERVE)


def test_the_handover_pose_turns_the_persons_part_toward_them():
    X = X_OBSERVE.copy()
    X[:3, 3] = [0.45, 0.0, 0.03]
    part = X[:3, 3] + [0.06, 0.0, 0.0]                     # the handle points along +x at the grasp
    X_U = handover_pose(X, part, (0.35, 0.45, 0.25), (0.35, 0.95, 0.25))
    r_W = X_U[:3, :3] @ (X[:3, :3].T @ (part - X[:3, 3]))
    assert np.allclose(X_U[:3, 3], [0.35, 0.45, 0.25])
    assert r_W[1] > 0.059 and abs(r_W[0]) < 1e-6          # now it points at the person (+y)
    assert np.allclose(X_U[:3, 2], X[:3, 2])              # turned about the vertical only


def test_a_side_grasp_is_held_out_with_its_fingers_toward_the_person_not_its_palm():
    # e2e 70017/0: a standing spray bottle grasped from the side, its trigger on the palm's side. Turned
    # so that the trigger faced the person, the palm did too and the wrist sat on their hand: the arm
    # pushed off it for 10 s and never arrived. A turn that keeps the arm on the robot's side wins.
    X = np.eye(4)
    X[:3, :3] = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])   # approach +x, closing +y
    X[:3, 3] = [0.5, 0.0, 0.09]
    part = X[:3, 3] + [-0.03, 0.0, 0.1]                    # the trigger above, 3 cm toward the palm
    handover, person = (0.35, 0.45, 0.25), (0.35, 0.95, 0.25)
    ideal = handover_pose(X, part, handover, person, steps_deg=(0,))
    assert ideal[1, 2] < -0.99                              # the part at the person: the palm at them too
    X_U = handover_pose(X, part, handover, person)
    z, out = X_U[:3, 2], np.array([0.35, 0.45]) / np.linalg.norm([0.35, 0.45])
    assert z[1] >= -0.5 and z[:2] @ out >= -0.5 and abs(z[2]) < 1e-9
    r_W = X_U[:3, :3] @ (X[:3, :3].T @ (part - X[:3, 3]))
    assert r_W[1] >= -1e-9                                  # the trigger turned at most sideways, not away
    assert clear_of_person(X_U, handover, person) and not clear_of_person(ideal, handover, person)
    top = X_OBSERVE.copy()
    top[:3, 3] = handover
    assert clear_of_person(top, handover, person)          # from above: the wrist is over the object


def test_the_hand_waits_reaches_and_holds():
    model = HandModel(HandConfig(), p_O_hold=np.array([0.0, 0.0, 0.05]), mass_kg=0.2)
    s = model.initial_state()
    X_WO = np.eye(4)
    X_WO[:3, 3] = [0.35, 0.45, 0.25]                      # presented, still
    for k in range(1000):
        s = model.step(s, k * 0.002, 0.002, X_WO, np.zeros(3))
    assert s.mode == "hold" and np.linalg.norm(s.grip_W - [0.35, 0.45, 0.30]) < 0.013
    torque, force = model.force(s, X_WO, np.zeros(6), robot_gripping=True)
    pull = force - [0.0, 0.0, 0.2 * 9.81]                  # minus the weight it carries
    assert pull[1] > 10.0                                   # pulling back toward the person (+y) ...
    assert np.linalg.norm(pull) <= HandConfig().max_force_n + 1e-6       # ... with a bounded force
    assert state_from_vector(state_to_vector(s)).mode == "hold"


def test_a_tall_object_standing_where_it_rests_is_not_taken_off_the_table():
    # e2e 70017/0: a spray bottle standing on the table has its trigger 0.2 m up, within reach: the person
    # took it off the table before the robot had even looked. Presented means moved from where it rested
    # (a drill presented no higher than it stood is taken: e2e 70032/1).
    resting = np.eye(4)
    resting[:3, 3] = [0.3, 0.3, 0.0]
    model = HandModel(HandConfig(), p_O_hold=np.array([0.0, 0.0, 0.2]), mass_kg=0.5,
                      com_O=np.array([0.0, 0.0, 0.1]), rest_com_W=np.array([0.3, 0.3, 0.1]))
    lifted, presented_low = resting.copy(), resting.copy()
    lifted[2, 3] = 0.06
    presented_low[:3, 3] = [0.3, 0.4, 0.0]                 # carried 10 cm toward the person, no higher
    modes = {}
    for name, pose in (("resting", resting), ("lifted", lifted), ("presented_low", presented_low)):
        s = model.initial_state()
        for k in range(400):
            s = model.step(s, k * 0.002, 0.002, pose, np.zeros(3))
        modes[name] = s.mode
    assert modes == {"resting": "wait", "lifted": "reach", "presented_low": "reach"}


def test_an_unwilling_person_never_reaches_and_objects_on_the_table_are_left_alone():
    X_WO = np.eye(4)
    X_WO[:3, 3] = [0.35, 0.45, 0.25]
    unwilling = HandModel(HandConfig(willing=False), np.zeros(3), 0.2)
    on_table = X_WO.copy()
    on_table[:3, 3] = [0.35, 0.25, 0.02]
    willing = HandModel(HandConfig(), np.zeros(3), 0.2)
    for model, pose in ((unwilling, X_WO), (willing, on_table)):
        s = model.initial_state()
        for k in range(1000):
            s = model.step(s, k * 0.002, 0.002, pose, np.zeros(3))
        assert s.mode == "wait"


def test_a_final_approach_stopped_short_on_its_line_closes_and_one_stopped_beside_it_moves_on():
    phases, s = run(a_grasp(), holding, pull_at_s=1.0, stuck_G=[0.0, 0.0, 0.015])   # fingers on the table
    assert phases[:3] == ["observe", "approach", "grasp"] and phases[-1] == "done"
    phases, s = run(a_grasp(), holding, pull_at_s=1.0, stuck_G=[0.015, 0.0, 0.0])   # 1.5 cm beside the grasp
    assert "grasp" not in phases and phases[-1] == "failed"          # backs off; never closes beside it
    assert "every grasp was blocked" in s.reason and "grasp 1 blocked 1.5 cm short" in s.notes


def test_arriving_at_the_handover_pose_while_still_moving_presents():
    """A person who takes hold early keeps the arm from settling: it presents as soon as it is there."""
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig())
    s = core.initial_state()
    grasp = a_grasp()
    s = core.step(s, 0.0, np.zeros(6), X_OBSERVE, 0.0, 0.085, grasp, grasp.person_point_W)
    s = dataclasses.replace(s, phase="transport", X_WD=s.X_WG_handover)
    moving = core.step(s, 1.0, np.zeros(6), s.X_WD.copy(), 0.05, 0.03, grasp, grasp.person_point_W)
    assert moving.phase == "present"
    away = s.X_WD.copy()
    away[:3, 3] += [0.0, 0.0, 0.03]                                   # 3 cm off: still on its way
    assert core.step(s, 1.0, np.zeros(6), away, 0.05, 0.03, grasp, grasp.person_point_W).phase == "transport"


def test_the_handover_turn_keeps_the_arm_on_its_branch():
    from handover_drake.supervision import presented_pose, same_branch
    config = SupervisorConfig()
    X_WG = X_OBSERVE.copy()
    X_WG[:3, 3] = [0.45, 0.05, 0.03]
    flips = {0: np.array([0.0, -1.0, 2.0, -1.0, -1.5, 0.0])}        # the ideal turn only on the other branch

    def ik(X, q_reference):
        turned = abs(np.arctan2(X[1, 0], X[0, 0]) - np.arctan2(X_WG[1, 0], X_WG[0, 0])) > 1e-3
        at_handover = np.allclose(X[:3, 3], config.handover_xyz)
        if at_handover and not turned:
            return flips[0]
        return np.asarray(q_reference, float) + 0.1
    q_grasp = np.array([0.0, -1.0, -2.0, -1.0, 1.5, 0.0])
    X_U, on_branch, _ = presented_pose(X_WG, q_grasp, None, ik, config)
    assert on_branch and not np.allclose(X_U[:3, :3], X_WG[:3, :3])      # a turned pose on the branch
    assert not same_branch(flips[0], q_grasp) and same_branch(q_grasp + 0.2, q_grasp)


def test_a_grasp_whose_lift_turns_the_arm_over_is_not_presented_from_the_lift():
    # Table 6 exploration, power drill 69400: the lift's solution on the grasp's branch had the camera mount
    # 12 mm off the forearm (under the 15 mm margin), the nearest clear one was on another branch, and the
    # controller swung the held drill 2.6 rad round at the shoulder into the forearm. Such a grasp is not
    # presentable (the planner takes another); the same grasp with a lift on its branch is.
    from handover_drake.supervision import presented_pose
    config = SupervisorConfig()
    X_WG = X_OBSERVE.copy()
    X_WG[:3, 3] = [0.45, 0.05, 0.03]
    q_grasp = np.array([0.0, -0.9, 1.7, -0.5, -2.4, -1.5])
    other_branch = np.array([-2.7, -2.1, -1.7, -2.8, -5.0, -1.6])

    def ik_turning_over(X, q_reference):
        lifted = X[2, 3] > X_WG[2, 3] + 0.5 * config.lift_m
        return other_branch if lifted and np.allclose(q_reference, q_grasp) else np.asarray(q_reference) + 0.05
    assert not presented_pose(X_WG, q_grasp, None, ik_turning_over, config).from_lift
    assert presented_pose(X_WG, q_grasp, None, lambda X, q: np.asarray(q) + 0.05, config).from_lift


def test_the_transport_turns_the_wrist_the_way_that_keeps_it_off_the_forearm():
    """e2e 70014/0: a power drill held from the side; the straight joint route from the lift to the hand-over
    pose's nearest IK solution turns wrist 2 from -2.5 to -3.7 rad and presses the gripper into the forearm
    (108 N for 10 s in the simulation). The route hint the supervisor leads the transport by is clear along
    its whole way. (With the gripper's boxes checked, that solution's housing is 12 mm off the forearm at
    its end already, and the hand-over pose is another turn, reached without the wrist passing the forearm.)"""
    from handover_drake.arm_model import ArmModel
    from handover_drake.scenario import load_scenario
    from handover_drake.settings import make_ik, make_route, planner_config, supervisor_config
    from handover_drake.supervision import presented_pose
    scenario = load_scenario(None)
    reaching = planner_config(scenario)
    ik, route, config = make_ik(scenario, reaching), make_route(scenario, reaching), supervisor_config(scenario)
    arm = ArmModel.for_scenario(scenario)
    X_WG = np.array([[-0.1037, -0.7033, -0.7033, 0.3495], [-0.1909, 0.7080, -0.6799, -0.1052],
                     [0.9761, 0.0637, -0.2077, 0.1801], [0.0, 0.0, 0.0, 1.0]])
    X_WG[:3, :3] = np.linalg.qr(X_WG[:3, :3])[0] * np.sign(np.diag(np.linalg.qr(X_WG[:3, :3])[1]))
    q_grasp = ik(X_WG, np.asarray(scenario.robot.observation_q, float))
    lift = X_WG.copy()
    lift[2, 3] += config.lift_m
    q_lift = ik(lift, q_grasp)
    part = np.array([0.3888, -0.1459, 0.0576])      # the handle the person asked to hold

    def clear(q_to):
        along = np.linspace(0.0, 1.0, 20)[:, None]
        return bool(np.all(arm.self_collision_free_many(q_lift + along * (q_to - q_lift))))
    new = presented_pose(X_WG, q_grasp, part, ik, config, route)
    assert new.from_lift
    assert not clear(np.array([1.02, -1.25, 1.72, -0.08, -3.73, 1.83]))     # the transport 70014/0 took
    assert clear(new.q) and np.allclose(arm.grasp_pose(new.q), new.X_WG, atol=1e-6)
    core = HandoverSequence(arm.grasp_pose(q_grasp), q_grasp, config, ik, route)
    s = dataclasses.replace(core.initial_state(), phase="lift", X_WD=lift, X_WG_lift=lift, X_WG_handover=new.X_WG,
                            q_handover=new.q)
    s = core.step(s, 1.0, q_lift, lift, 0.0, 0.05, a_grasp(), None)
    assert s.phase == "transport" and np.allclose(s.q_D, new.q)


def test_a_retreat_out_of_reach_along_the_fingers_goes_straight_up():
    grasp = a_grasp()
    X_U = X_OBSERVE.copy()
    X_U[:3, 3] = [0.35, 0.45, 0.25]

    def ik(X, q_reference):                 # only what is above 30 cm is reachable
        return None if X[2, 3] < 0.3 else np.zeros(6)
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig(), ik=ik)
    s = dataclasses.replace(core.initial_state(), phase="release", since_s=0.0, X_WD=X_U)
    s = core.step(s, 1.0, np.zeros(6), X_U, 0.0, 0.085, grasp, None)
    assert s.phase == "retreat"
    assert np.allclose(s.X_WD[:3, 3], [0.35, 0.45, 0.35])    # the fingers point down: backing out is up
    X_side = X_U.copy()
    X_side[:3, :3] = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])   # fingers along +x
    s = dataclasses.replace(core.initial_state(), phase="release", since_s=0.0, X_WD=X_side)
    s = core.step(s, 1.0, np.zeros(6), X_side, 0.0, 0.085, grasp, None)
    assert np.allclose(s.X_WD[:3, 3], [0.35, 0.45, 0.35])    # not 10 cm back along x: up instead


def test_a_retreat_reached_only_by_turning_the_arm_over_goes_home_instead():
    X_U = X_OBSERVE.copy()
    X_U[:3, 3] = [0.35, 0.45, 0.25]
    flipped = np.array([-2.2, -3.3, 0.5, -0.4, -2.0, -3.1])

    def ik(X, q_reference):                 # every pose but home only on the far branch
        return np.zeros(6) if np.allclose(X, X_OBSERVE) else flipped
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig(), ik=ik)
    s = dataclasses.replace(core.initial_state(), phase="release", since_s=0.0, X_WD=X_U)
    s = core.step(s, 1.0, np.zeros(6), X_U, 0.0, 0.085, a_grasp(), None)
    assert s.phase == "retreat" and np.allclose(s.X_WD, X_OBSERVE)


def test_the_approach_follows_the_planned_branch_with_the_fingers_opened_for_the_grasp():
    # Two IK branches reach every pose; the planner's grasp is on the far one (the arm's nearest from
    # the observation pose folds past a limit on the way down). The route hint goes to that branch,
    # and the fingers open to the planner's opening, not the full stroke.
    near, far = np.zeros(6), np.array([-0.9, -1.6, 2.2, 0.9, 1.57, 0.6])

    def ik(X, q_reference):
        q_reference = np.asarray(q_reference, float)
        return min((near, far), key=lambda q: np.linalg.norm(q - q_reference)) + 0.01 * X[2, 3]
    result = a_grasp()
    planned = dataclasses.replace(result.grasp, q=far, opening_m=0.047)
    result = dataclasses.replace(result, grasp=planned, runners_up=())
    core = HandoverSequence(X_OBSERVE, near, SupervisorConfig(), ik=ik)
    s = core.step(core.initial_state(), 0.0, near, X_OBSERVE, 0.0, 0.085, result, result.person_point_W)
    assert s.phase == "approach" and np.allclose(s.q_D, far, atol=0.01)
    assert s.width_command_m == 0.047
    plain = core.step(core.initial_state(), 0.0, near, X_OBSERVE, 0.0, 0.085, a_grasp(), None)
    assert np.allclose(plain.q_D, near, atol=0.01) and plain.width_command_m == 0.085   # none named


def test_an_arm_at_rest_short_of_the_handover_pose_is_not_a_pull_a_pull_from_there_is():
    # Measured: a toy plane held by its wing left the arm 13 mm short of the hand-over pose at rest;
    # against the set-point that read as the person pulling (12 mm), and the robot let go into the air.
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig())
    grasp = a_grasp()
    s = core.step(core.initial_state(), 0.0, np.zeros(6), X_OBSERVE, 0.0, 0.085, grasp, grasp.person_point_W)
    s = dataclasses.replace(s, phase="present", since_s=0.0, X_WD=s.X_WG_handover, grasp_width_m=0.03)
    short = s.X_WD.copy()
    short[:3, 3] += [0.0, -0.013, 0.0]
    for k in range(100):                                        # 1 s at rest, 13 mm off the set-point
        s = core.step(s, 0.01 * k, np.zeros(6), short, 0.0, 0.03, grasp, grasp.person_point_W)
    assert s.phase == "present" and np.allclose(s.rest_W, short[:3, 3])
    pulled = short.copy()
    pulled[:3, 3] += [0.0, 0.02, 0.0]                           # the person pulls 2 cm from there
    for k in range(100, 130):
        s = core.step(s, 0.01 * k, np.zeros(6), pulled, 0.0, 0.03, grasp, grasp.person_point_W)
    assert s.phase == "release"


def test_the_person_has_one_place_in_the_scenario_that_the_hand_and_the_supervisor_share(default_scenario):
    from handover_drake.person.hand import hand_config
    from handover_drake.settings import supervisor_config

    moved = dataclasses.replace(default_scenario, user=dataclasses.replace(default_scenario.user,
                                                                          person_xyz=[0.5, 0.9, 0.3]))
    hand, supervisor = hand_config(moved, willing=False), supervisor_config(moved)
    assert supervisor.person_xyz == (0.5, 0.9, 0.3) and not hand.willing
    assert np.allclose(hand.rest_W, [0.5, 0.65, 0.2]) and np.allclose(hand.body_W, [0.5, 1.05, 0.3])
    assert hand_config(default_scenario) == HandConfig()          # the defaults are the default person's


def test_the_persons_hand_is_avoided_on_the_way_and_not_while_it_takes_the_object():
    from handover_drake.messages import Obstacle
    from handover_drake.supervision import PHASES, Phase, SupervisorState
    scene = (Obstacle(np.zeros(3), 0.03, "object", "mug"),)
    person = tuple(Obstacle(np.ones(3), 0.05, "person", name) for name in ("hand", "forearm", "upper_arm", "torso"))
    kept = {phase: [o.name for o in HandoverSequence.obstacles(SupervisorState(phase=phase), scene, person)]
            for phase in PHASES}
    assert kept[Phase.TRANSPORT] == ["mug", "hand", "forearm", "upper_arm", "torso"]
    for phase in (Phase.PRESENT, Phase.RELEASE, Phase.RETREAT):
        assert kept[phase] == ["mug", "upper_arm", "torso"]
    assert sum(len(names) == 5 for names in kept.values()) == len(PHASES) - 3
    assert Phase.LIFT == "lift" and PHASES.index("present") == 5          # the phase port's index, as logged


def test_a_stop_holds_the_arm_where_it_is_and_the_gripper_as_it_is_whatever_the_phase():
    core = HandoverSequence(X_OBSERVE, np.zeros(6), SupervisorConfig(patience_s=5.0))
    s = core.initial_state()
    grasp = a_grasp()
    for k in range(2000):                         # a scripted run into the transport, holding a 3 cm object
        s = core.step(s, k * 0.01, np.zeros(6), s.X_WD.copy(), 0.0, holding(s, k * 0.01), grasp,
                      grasp.person_point_W)
        if s.phase == "transport":
            break
    assert s.phase == "transport"
    X_WG = s.X_WD.copy()
    X_WG[:3, 3] += [0.01, -0.02, 0.005]           # where the arm is, on its way
    q = np.full(6, 0.3)
    stopped = core.stop(s, 20.0, q, X_WG, 2)
    assert stopped.phase == "failed" and stopped.reason == "stopped: the face camera was lost"
    np.testing.assert_allclose(stopped.X_WD, X_WG)
    np.testing.assert_allclose(stopped.q_D, q)
    assert stopped.width_command_m == s.width_command_m and core.gripper_command(stopped) < 0.03   # still holding
    later = core.step(stopped, 21.0, q, X_WG, 0.0, 0.03, grasp, grasp.person_point_W)
    np.testing.assert_allclose(later.X_WD, X_WG)                   # and stays there
    assert core.stop(later, 22.0, q, X_WG, 1).reason == stopped.reason      # the first stop's reason stays
