"""UR5e closed-form inverse kinematics: round trips, reach, limits."""

import dataclasses

import numpy as np
import pytest

from handover_drake.grasping.ur5e_ik import closest_solution, forward, inverse


def angle_error(a, b):
    return np.abs((np.asarray(a) - np.asarray(b) + np.pi) % (2 * np.pi) - np.pi)


def test_every_solution_reaches_the_pose_and_one_is_the_original():
    rng = np.random.default_rng(3)
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 6)
        X = forward(q)
        solutions = inverse(X)
        assert solutions and all(np.allclose(forward(s), X, atol=1e-6) for s in solutions)
        assert min(angle_error(s, q).max() for s in solutions) < 1e-6


def test_generic_poses_have_up_to_eight_solutions():
    X = forward([0.3, -1.2, 1.1, -1.4, -1.5, 0.2])
    assert 2 <= len(inverse(X)) <= 8


def test_out_of_reach_gives_no_solution():
    X = np.eye(4)
    X[:3, 3] = [1.5, 0.0, 0.3]                # beyond the arm's 0.85 m reach
    assert inverse(X) == []
    assert closest_solution(X, np.zeros(6)) is None


def test_closest_solution_respects_limits_and_stays_near_the_reference():
    q_ref = np.array([-0.27, -1.32, 0.5, -0.76, -1.58, -0.26])
    target = forward(q_ref + 0.05)
    q = closest_solution(target, q_ref)
    assert np.allclose(forward(q), target, atol=1e-6)
    assert np.abs(q - q_ref).max() < 0.1
    assert abs(q[2]) <= np.pi


def test_an_approach_that_would_fold_the_elbow_past_its_limit_is_taken_on_another_branch():
    from handover_drake.grasping.planner import PlannerConfig, X_tool0_G, reach, straight_approach
    from handover_drake.grasping.ur5e_ik import PLANNING_LIMITS
    config = PlannerConfig(np.eye(4), np.array([-0.27, -1.32, 0.5, -0.76, -1.58, -0.26]))
    for elbow in (2.5, 2.9):                                     # the planning limit is 2.75 rad
        q = np.array([-0.27, -2.2, elbow, -2.1, -1.57, -0.26])
        X_WG = forward(q) @ X_tool0_G()                          # approach roughly straight down
        pre = X_WG.copy()
        pre[:3, 3] -= config.pregrasp_m * X_WG[:3, 2]
        q_pre = reach(pre, config)
        assert q_pre is not None and reach(X_WG, config) is not None   # each alone reachable
        q_end = straight_approach(X_WG, config)
        if elbow < PLANNING_LIMITS[2]:
            assert np.allclose(q_end, q, atol=1e-6)              # the nearest branch, all the way
            continue
        # The nearest branch at the pre-grasp folds the elbow past the limit on the way down (it would
        # turn over mid-line); another branch reaches the whole line.
        assert abs(reach(X_WG, config, q_pre)[2] - q_pre[2]) > 0.6 or abs(q_pre[2]) > 2.6
        assert q_end is not None and abs(q_end[2]) <= PLANNING_LIMITS[2]
        assert np.allclose(forward(q_end) @ X_tool0_G(), X_WG, atol=1e-6)
        q_start = reach(pre, config, q_end)
        assert np.max(np.abs(q_start - q_end)) < 1.2              # the same branch at both ends
        refused = dataclasses.replace(config, accept_q=lambda Q, q_end=q_end: np.linalg.norm(Q - q_end, axis=-1) > 1.0)
        other = straight_approach(X_WG, refused)                  # that branch ruled out: another or none
        assert other is None or np.linalg.norm(other - q_end) > 1.0


def test_a_route_that_folds_the_wrist_into_the_forearm_turns_it_the_other_way(default_scenario):
    # Measured: from the observation pose to a knife by the base, the wrist turned the short way round
    # (-1.58 -> -4.71 rad) ran the gripper into the forearm; +1.57 (the same pose) passes clear.
    from handover_drake.arm_model import ArmModel
    from handover_drake.grasping.planner import free_route_turn
    arm = ArmModel.for_scenario(default_scenario)
    q_observe = np.array([-0.27, -1.32, 0.5, -0.76, -1.58, -0.26])
    q_short = np.array([-0.97, -1.57, 2.21, 0.93, -4.71, 0.6])
    route = [arm.self_collision_free(q_observe + s * (q_short - q_observe)) for s in np.linspace(0, 1, 21)]
    assert route[0] and route[-1] and not all(route)
    q = free_route_turn(q_observe, q_short, arm.self_collision_free_many)
    assert q is not None and np.allclose(np.delete(q, 4), np.delete(q_short, 4))
    assert q[4] == pytest.approx(q_short[4] + 2 * np.pi)
    assert all(arm.self_collision_free(q_observe + s * (q - q_observe)) for s in np.linspace(0, 1, 41))
    assert free_route_turn(q_observe, q_short, lambda Q: np.zeros(len(Q), bool)) is None


def test_a_route_turn_is_the_nearest_clear_turn_of_all_of_them(default_scenario):
    """`free_route_turn` tries the nearest turn joint by joint before it enumerates them: the same answer as
    ranking all 2^k turns by their distance, on routes clear and blocked."""
    import itertools

    from handover_drake.arm_model import ArmModel
    from handover_drake.grasping.planner import free_route_turn
    from handover_drake.grasping.ur5e_ik import PLANNING_LIMITS
    arm = ArmModel.for_scenario(default_scenario)
    accept = arm.self_collision_free_many
    along = np.linspace(0.0, 1.0, 20)[1:-1, None]

    def reference(q_from, q_to, tries=8):
        if not accept(q_to[None])[0]:
            return None
        other = q_to - np.sign(q_to) * 2 * np.pi
        choices = [(q_to[j], other[j]) if abs(other[j]) <= PLANNING_LIMITS[j] + 1e-9 else (q_to[j],)
                   for j in range(6)]
        options = sorted((np.array(q) for q in itertools.product(*choices)),
                         key=lambda q: float(np.sum((q - q_from) ** 2)))
        return next((q for q in options[:tries] if np.all(accept(q_from + along * (q - q_from)))), None)
    rng = np.random.default_rng(3)
    answers = {"clear": 0, "turned": 0, "none": 0}
    for _ in range(400):
        q_from, q_to = (rng.uniform(-PLANNING_LIMITS, PLANNING_LIMITS) for _ in range(2))
        q, expected = free_route_turn(q_from, q_to, accept), reference(q_from, q_to)
        assert (q is None) == (expected is None)
        if q is not None:
            assert np.array_equal(q, expected)
            answers["clear" if np.array_equal(q, q_to) else "turned"] += 1
        else:
            answers["none"] += 1
    assert min(answers.values()) >= 5, answers        # all three kinds of answer were asked for


def test_the_planners_batched_self_collision_check_gives_the_plants_answer_at_every_configuration(default_scenario):
    # The route checks evaluate the arm's spheres for many configurations at once by the closed-form DH
    # chain (calibrated from the plant): the same sphere centres to 1e-12 m and the same answers as the
    # one-configuration checks through the plant, on 3000 random configurations.
    from handover_drake.arm_model import ArmModel
    arm = ArmModel.for_scenario(default_scenario)
    Q = np.random.default_rng(11).uniform(-np.pi, np.pi, (3000, 6))
    z = arm.grasp_pose(np.asarray(default_scenario.robot.observation_q, float))[2, 3] - 0.6
    assert np.abs(arm.sphere_positions_many(Q[:200])[:, :-1]
                  - np.array([arm.sphere_positions(q) for q in Q[:200]])).max() < 1e-12
    free = np.array([arm.self_collision_free(q) for q in Q])
    above = np.array([arm.links_above(q, z) for q in Q])
    assert 0.2 < free.mean() < 0.95 and 0.2 < above.mean() < 0.95       # both answers occur
    assert np.array_equal(arm.self_collision_free_many(Q), free)
    assert np.array_equal(arm.links_above_many(Q, z), above)
    assert np.array_equal(arm.free_and_above_many(Q, z), free & above)


def test_the_arms_gap_to_obstacle_spheres_counts_its_links_not_the_gripper(default_scenario):
    # The planner keeps the arm's own spheres off the controller's obstacle spheres (`ArmModel.obstacle_gaps_many`):
    # the gap, at each configuration, is the nearest link sphere's surface to the nearest obstacle's, through the
    # plant's sphere centres; a sphere round the gripper alone does not count.
    from handover_drake.arm_model import ArmModel
    arm = ArmModel.for_scenario(default_scenario)
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, (40, 6))
    centres = np.array([[0.4, -0.2, 0.15], [0.3, 0.3, 0.4], [-0.2, 0.5, 0.1]])
    radii = np.array([0.03, 0.05, 0.02])
    links = np.array([not s.gripper and s.radius_m > 0 for s in arm.spheres])
    sphere_radii = np.array([s.radius_m for s in arm.spheres])[links]
    expected = [min(np.linalg.norm(p - c) - r - rs for p, rs in zip(arm.sphere_positions(q)[links], sphere_radii)
                    for c, r in zip(centres, radii)) for q in Q]
    assert np.abs(arm.obstacle_gaps_many(Q, centres, radii) - expected).max() < 1e-9
    assert np.all(np.isinf(arm.obstacle_gaps_many(Q, np.zeros((0, 3)), np.zeros(0))))
    q = np.asarray(default_scenario.robot.observation_q, float)
    X_WG = arm.grasp_pose(q)
    round_the_gripper = arm.obstacle_gaps_many(q[None], X_WG[:3, 3][None], np.array([0.01]))[0]
    assert round_the_gripper > 0.05          # the wrist's spheres end 5 cm and more behind the grasp frame
    assert arm.obstacle_gaps_many(q[None], arm.sphere_positions(q)[links][:1], np.array([0.01]))[0] < 0.0


def test_batched_forward_kinematics_is_the_one_pose_forward_and_reaches_every_inverse_solution():
    from handover_drake.grasping.ur5e_ik import forward, forward_many, inverse
    rng = np.random.default_rng(3)
    Q = rng.uniform(-np.pi, np.pi, (50, 6))
    assert np.array_equal(forward_many(Q), np.array([forward(q) for q in Q]))
    for q in Q[:10]:
        solutions = inverse(forward(q))
        assert 1 <= len(solutions) <= 8
        assert np.allclose(forward_many(np.array(solutions)), forward(q), atol=1e-9)


def test_the_compiled_inverse_gives_the_numpy_solutions():
    # The planner solves thousands of poses a plan with the compiled `inverse`; `inverse_numpy` is the
    # reference: the same solutions in the same order, reachable and out of reach. Bit for bit where
    # numpy's arccos and arctan2 are the C library's; on a CPU with AVX-512 numpy has its own, which differ
    # in the last place: an angle at +-pi comes out at the other end of the turn, and at the wrist's
    # singularity (q5 = 0, where only q4 + q6 counts) the two may split the solutions differently: there
    # every solution of both reaches the pose.
    from handover_drake.grasping.ur5e_ik import forward, inverse, inverse_numpy
    rng = np.random.default_rng(7)
    counts = []
    for k in range(3000):
        q = rng.uniform(-np.pi, np.pi, 6)
        singular = k % 7 == 0
        if singular:
            q[4] = 0.0                                  # the wrist singular: q6 free
        X = forward(q)
        if k % 11 == 0:
            X[:3, 3] *= 3.0                             # out of reach
        compiled, reference = inverse(X), inverse_numpy(X)
        if singular:
            assert (len(compiled) == 0) == (len(reference) == 0)
            assert all(np.allclose(forward(a), X, atol=1e-6) for a in compiled + reference)
            continue
        assert len(compiled) == len(reference)
        for a, b in zip(compiled, reference):
            assert np.all(np.abs((a - b + np.pi) % (2 * np.pi) - np.pi) < 1e-9)
        counts.append(len(compiled))
    assert {0, 8} <= set(counts)


def test_the_compiled_limits_turn_gives_the_numpy_choices_bit_for_bit():
    from handover_drake.grasping.ur5e_ik import JOINT_LIMITS, PLANNING_LIMITS, within_limits, within_limits_numpy
    rng = np.random.default_rng(8)
    kept = []
    for k in range(2000):
        solutions = inverse(forward(rng.uniform(-np.pi, np.pi, 6)))
        reference = rng.uniform(-7.0, 7.0, 6)                        # beyond the limits too
        limits = PLANNING_LIMITS if k % 2 else JOINT_LIMITS
        compiled, reference_answer = within_limits(solutions, reference, limits), \
            within_limits_numpy(solutions, reference, limits)
        assert len(compiled) == len(reference_answer)
        assert all(np.array_equal(a, b) for a, b in zip(compiled, reference_answer))
        kept.append(len(compiled) / max(len(solutions), 1))
    assert 0.0 < np.mean(kept) < 1.0                               # some solutions turned out of the limits


def _gripper_gaps_in_the_station(scenario, Q):
    """For each configuration, the station's own signed distance (its scene graph) between each gripper
    geometry (housing, camera_mount; finger and pad as `fingers`) and the upper arm's and forearm's capsules:
    {(name, link index): distance} per row of Q."""
    from handover_drake.arm_model import LINK_CAPSULES
    from handover_drake.station import build_holding_diagram

    root, station = build_holding_diagram(scenario)
    plant, scene_graph = station.plant, station.scene_graph
    context = root.CreateDefaultContext()
    plant_context, sg_context = plant.GetMyMutableContextFromRoot(context), scene_graph.GetMyContextFromRoot(context)
    inspector = scene_graph.model_inspector()
    link_of = {plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(c.frame, station.ur5e).index()): n
               for n, c in enumerate(LINK_CAPSULES)}
    gripper = {plant.GetBodyFrameIdOrThrow(b) for b in plant.GetBodyIndices(station.gripper)}
    seen = []
    for q in Q:
        plant.SetPositions(plant_context, station.ur5e, q)
        gaps = {}
        for pair in scene_graph.get_query_output_port().Eval(sg_context).ComputeSignedDistancePairwiseClosestPoints(0.3):
            ids = (pair.id_A, pair.id_B) if inspector.GetFrameId(pair.id_A) in gripper else (pair.id_B, pair.id_A)
            link = link_of.get(inspector.GetFrameId(ids[1]))
            if inspector.GetFrameId(ids[0]) not in gripper or link is None:
                continue
            name = inspector.GetName(ids[0]).split("::")[-1]
            key = ("fingers" if name in ("finger", "pad") else name, link)
            gaps[key] = min(gaps.get(key, np.inf), pair.distance)
        seen.append(gaps)
    return seen


def test_the_self_collision_check_sees_the_grippers_boxes_and_the_links_capsules_as_the_station_has_them(
        default_scenario):
    # On 300 random configurations: the housing's and the camera mount's distances from the upper arm and the
    # forearm are the station's own to 0.5 mm; the fingers' box (any opening) is never farther than the
    # fingers and pads are.
    from handover_drake.arm_model import GRIPPER_BOXES, ArmModel
    arm = ArmModel.for_scenario(default_scenario)
    Q = np.random.default_rng(5).uniform(-np.pi, np.pi, (300, 6))
    model = arm.gripper_gaps_many(Q)
    names = [box.name for box in GRIPPER_BOXES]
    compared = {"housing": 0, "camera_mount": 0, "fingers": 0}
    for k, exact in enumerate(_gripper_gaps_in_the_station(default_scenario, Q)):
        for (name, link), distance in exact.items():
            if not 0.0 < distance < 0.25:
                continue
            mine = model[k, names.index(name), link]
            compared[name] += 1
            if name == "fingers":
                assert mine <= distance + 1e-4, (k, name, link, mine, distance)
            else:
                assert abs(mine - distance) < 5e-4, (k, name, link, mine, distance)
    assert min(compared.values()) > 100, compared


def test_a_route_that_runs_the_housing_into_the_forearms_wrist_end_is_not_clear(default_scenario):
    # Table 6 exploration, power drill 65521's first grasp (seed 160): on the straight route from the
    # observation pose to its pre-grasp the housing runs 10 mm into the forearm's capsule near its wrist end,
    # where no control sphere is (every sphere was 1.5 cm clear); the arm stopped against itself.
    from handover_drake.arm_model import ArmModel
    arm = ArmModel.for_scenario(default_scenario)
    q_observe = np.asarray(default_scenario.robot.observation_q, float)
    q_pre = np.array([0.57, -1.34, 2.63, -1.94, -3.43, -2.37])
    q = q_observe + 0.83 * (q_pre - q_observe)
    exact = _gripper_gaps_in_the_station(default_scenario, q[None])[0]
    assert exact[("housing", 1)] < -0.005                 # the station's geometry: 5 mm or more inside
    assert arm.gripper_gaps_many(q[None])[0, 0, 1] < 0.0
    assert not arm.self_collision_free(q) and not arm.self_collision_free_many(q[None])[0]
    assert arm.self_collision_free(q_observe) and arm.self_collision_free(q_pre)
