"""CoGrasp scoring: Eq. 5 exactly, vectorised; prefers grasps away from the hand."""

import numpy as np

from handover_drake.grasping.antipodal import grasp_pose
from handover_drake.grasping.cograsp import cograsp_scores, gripper_points, hand_points, mean_squared_distances


def test_mean_squared_distance_equals_the_pairwise_definition():
    rng = np.random.default_rng(0)
    a = [rng.normal(size=(30, 3)), rng.normal(size=(12, 3)) + 1.0]
    b = [rng.normal(size=(20, 3)), rng.normal(size=(7, 3)) - 2.0, rng.normal(size=(5, 3))]
    fast = mean_squared_distances(a, b)
    slow = np.array([[np.mean([np.sum((x - y) ** 2) for x in ca for y in cb]) for cb in b] for ca in a])
    assert np.allclose(fast, slow)


def test_cograsp_prefers_the_grasp_away_from_a_hand():
    # A 24 cm long object along x at x in [0.3, 0.54]; the person's hand holds its left end.
    hand = np.eye(4)
    hand[:3, :3] = np.array([[1, 0, 0], [0, -1, 0], [0, 0, -1]], float)    # palm facing down onto it
    hand[:3, 3] = [0.33, 0.0, 0.08]
    down, across = np.array([0.0, 0.0, -1.0]), np.array([0.0, 1.0, 0.0])
    near = grasp_pose(np.array([0.36, 0.0, 0.03]), across, down)
    far = grasp_pose(np.array([0.51, 0.0, 0.03]), across, down)
    side = grasp_pose(np.array([0.36, 0.0, 0.03]), np.array([0.0, 0.0, 1.0]), -across)
    grasps = [near, far, side]
    scores = cograsp_scores([gripper_points(X, 0.05) for X in grasps], np.array([X[:3, 2] for X in grasps]),
                            [hand_points(hand)], np.array([hand[:3, 2]]))
    assert scores["S_d"][1] > scores["S_d"][0]                    # the far grasp is farther from the hand
    assert scores["S_a"][2] > scores["S_a"][0]                    # from the side beats the hand's direction
    assert scores["C"][2] > scores["C"][0] and scores["C"][1] > scores["C"][0]   # the near top grasp is worst
    top_only = cograsp_scores([gripper_points(X, 0.05) for X in grasps[:2]], np.array([X[:3, 2] for X in grasps[:2]]),
                              [hand_points(hand)], np.array([hand[:3, 2]]))
    assert int(np.argmax(top_only["C"])) == 1                     # same direction: the far one wins
