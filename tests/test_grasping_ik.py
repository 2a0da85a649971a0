"""UR5e closed-form inverse kinematics: round trips, reach, limits."""

import numpy as np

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


def test_an_approach_that_would_fold_the_elbow_past_its_limit_is_not_straight():
    from handover_drake.grasping.planner import PlannerConfig, X_tool0_G, reach, straight_approach
    config = PlannerConfig(np.eye(4), np.array([-0.27, -1.32, 0.5, -0.76, -1.58, -0.26]))
    for elbow, straight in ((2.5, True), (2.9, False)):          # the planning limit is 2.75 rad
        q = np.array([-0.27, -2.2, elbow, -2.1, -1.57, -0.26])
        X_WG = forward(q) @ X_tool0_G()                          # approach roughly straight down
        pre = X_WG.copy()
        pre[:3, 3] -= config.pregrasp_m * X_WG[:3, 2]
        assert reach(pre, config) is not None and reach(X_WG, config) is not None   # each alone reachable
        q_end = straight_approach(X_WG, config)
        if straight:
            assert np.allclose(q_end, q, atol=1e-6)
        else:
            assert q_end is None          # only on another branch: the arm would have to turn over mid-line
