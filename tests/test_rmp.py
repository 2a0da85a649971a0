"""RMP core and leaves (pure numpy): hand-computed forces and metrics, pullback and resolve."""

import numpy as np
import pytest

from handover_drake.rmp.core import Rmp, pullback, resolve
from handover_drake.rmp.leaves import (
    DistanceAvoidance,
    GoalAttractor,
    JointLimitAvoidance,
    OrientationAttractor,
    VelocityCap,
    rotation_error,
    soft_normalize,
)
from handover_drake.rmp.taskmaps import to_plane, to_sphere


def test_soft_normalisation_matches_the_formula_by_hand():
    v = np.array([0.3, 0.4, 0.0])                      # |v| = 0.5
    # h(0.5) = 0.5 + 0.04 log(1 + exp(-2 x 0.04 x 0.5)) = 0.526934
    assert np.allclose(soft_normalize(v, 0.04), v / 0.526934, atol=1e-6)
    assert np.allclose(soft_normalize(np.zeros(3), 0.04), 0.0)     # no division by zero at the goal


def test_goal_attractor_force_and_metric():
    leaf = GoalAttractor(gain=8.0, damping=34.0, softness_m=0.04, weight=2.0)
    rmp = leaf(np.zeros(3), np.array([0.1, 0.0, 0.0]), np.array([0.3, 0.4, 0.0]))
    expected = 8.0 * np.array([0.3, 0.4, 0.0]) / 0.526934 - 34.0 * np.array([0.1, 0.0, 0.0])
    assert np.allclose(rmp.f, expected, atol=1e-5)
    assert np.allclose(rmp.A, 2.0 * np.eye(3))


def test_orientation_attractor_on_a_rotation_about_z():
    c, s = np.cos(0.3), np.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    error = rotation_error(R, np.eye(3))
    assert np.allclose(error, [0, 0, 0.3])
    rmp = OrientationAttractor(gain=12.0, damping=30.0, softness_rad=0.08, weight=0.3)(error, np.zeros(3))
    h = 0.3 + 0.08 * np.log(1 + np.exp(-2 * 0.08 * 0.3))
    assert np.allclose(rmp.f, [0, 0, 12.0 * 0.3 / h]) and np.allclose(rmp.A, 0.3 * np.eye(3))


def test_rotation_error_near_a_half_turn_keeps_its_axis():
    R = np.diag([-1.0, -1.0, 1.0])                    # pi about z
    assert np.allclose(np.abs(rotation_error(R, np.eye(3))), [0, 0, np.pi], atol=1e-6)


def test_joint_limit_leaf_pushes_away_from_a_near_limit():
    leaf = JointLimitAvoidance(lower=(-1.0,), upper=(1.0,), gain=20.0, length_scale_rad=0.1, damping=20.0, weight=10.0)
    rmp = leaf(np.array([0.95]), np.array([0.2]))
    b_lo, b_hi = np.exp(-1.95 / 0.1), np.exp(-0.05 / 0.1)
    assert np.isclose(rmp.f[0], 20.0 * (b_lo - b_hi) - 20.0 * (b_lo + b_hi) * 0.2)
    assert rmp.f[0] < 0 and np.isclose(rmp.A[0, 0], 10.0 * (b_lo + b_hi))


def test_velocity_cap_is_silent_below_onset_and_brakes_above():
    leaf = VelocityCap(cap_rad_s=(1.0, 1.0), onset=0.7, gain=30.0, weight=10.0)
    rmp = leaf(np.array([0.5, 0.9]))
    assert rmp.A[0, 0] == 0 and rmp.f[0] == 0
    active = (0.9 - 0.7) / 0.3
    assert np.isclose(rmp.A[1, 1], 10.0 * active ** 2) and np.isclose(rmp.f[1], -30.0 * (0.9 - 0.7))


def test_distance_leaf_inside_and_outside_its_influence():
    leaf = DistanceAvoidance(influence_m=0.08, gain=6.0, length_scale_m=0.03, damping=30.0, weight=20.0)
    rmp = leaf(0.02, -0.1)
    assert np.isclose(rmp.f[0], 6.0 * np.exp(-0.02 / 0.03) + 30.0 * 0.1)
    assert np.isclose(rmp.A[0, 0], 20.0 * (1 - 0.02 / 0.08) ** 2)
    assert leaf(0.09, -1.0).inactive


def test_pullback_with_identity_metric_is_the_pseudoinverse():
    J = np.array([[1.0, 2.0, 0.5], [0.0, 1.0, -1.0]])
    f = np.array([0.3, -0.2])
    pulled = pullback(Rmp(f, np.eye(2)), J)
    assert np.allclose(pulled.A, J.T @ J)
    assert np.allclose(pulled.acceleration, np.linalg.pinv(J) @ f)


def two_link(q, qd, l1=0.5, l2=0.4):
    """Planar 2R arm: tip position, Jacobian and Jdot qd, analytic."""
    s1, c1, s12, c12 = np.sin(q[0]), np.cos(q[0]), np.sin(q[0] + q[1]), np.cos(q[0] + q[1])
    x = np.array([l1 * c1 + l2 * c12, l1 * s1 + l2 * s12])
    J = np.array([[-l1 * s1 - l2 * s12, -l2 * s12], [l1 * c1 + l2 * c12, l2 * c12]])
    w1, w12 = qd[0], qd[0] + qd[1]
    Jdot_qd = np.array([-l1 * c1 * w1 ** 2 - l2 * c12 * w12 ** 2, -l1 * s1 * w1 ** 2 - l2 * s12 * w12 ** 2])
    return x, J, Jdot_qd


def test_resolve_on_a_two_link_arm_matches_the_analytic_answer():
    q, qd = np.array([0.4, 0.9]), np.array([0.3, -0.2])
    x, J, Jdot_qd = two_link(q, qd)
    f = np.array([0.5, -0.3])
    # One task leaf: qdd = J^-1 (f - Jdot qd) exactly.
    qdd = resolve([pullback(Rmp(f, np.eye(2)), J, Jdot_qd)])
    assert np.allclose(J @ qdd + Jdot_qd, f)
    # Task leaf plus a joint-space leaf: the weighted least-squares solution
    # argmin |J qdd + Jdot qd - f|^2_A + |qdd - g|^2_B = (J^T A J + B)^-1 (J^T A (f - Jdot qd) + B g).
    A, B, g = np.diag([2.0, 1.0]), np.diag([0.5, 0.1]), np.array([1.0, -1.0])
    qdd = resolve([pullback(Rmp(f, A), J, Jdot_qd), Rmp(g, B)])
    assert np.allclose(qdd, np.linalg.solve(J.T @ A @ J + B, J.T @ A @ (f - Jdot_qd) + B @ g))


@pytest.mark.parametrize("map_name", ["plane", "sphere"])
def test_distance_task_maps_predict_the_distance_acceleration(map_name):
    """d_ddot = J_d qdd + Jdot_d qd, checked against a finite difference of d along a motion (test only)."""
    q, qd, qdd = np.array([0.4, 0.9]), np.array([0.3, -0.2]), np.array([0.7, 0.1])

    def distance_map(qq, vv):
        x, J, Jdq = two_link(qq, vv)
        p, pd, J3, b3 = np.append(x, 0.0), np.append(J @ vv, 0.0), np.vstack([J, np.zeros(2)]), np.append(Jdq, 0.0)
        if map_name == "plane":
            return to_plane(p, pd, J3, b3, np.array([0.0, 1.0, 0.0]), 0.1, 0.02)
        return to_sphere(p, pd, J3, b3, np.array([0.9, 0.9, 0.0]), 0.05)

    m = distance_map(q, qd)
    dt = 1e-5
    d = [distance_map(q + k * qd * dt + 0.5 * (k * dt) ** 2 * qdd, qd + k * qdd * dt).d for k in (-1, 0, 1)]
    assert np.isclose(m.d_dot, (d[2] - d[0]) / (2 * dt), atol=1e-6)
    assert np.isclose((m.J @ qdd + m.Jdot_qdot)[0], (d[2] - 2 * d[1] + d[0]) / dt ** 2, atol=1e-3)


def test_jerk_limit_and_integral_action():
    from handover_drake.rmp.command import GoalIntegrator, limit_jerk

    assert np.allclose(limit_jerk(np.array([1.0, -1.0, 0.1]), np.zeros(3), 150.0, 0.002), [0.3, -0.3, 0.1])
    integrator = GoalIntegrator(gain=300.0, radius_m=0.03)
    X_WD, X_WG = np.eye(4), np.eye(4)
    X_WD[:3, 3] = [0.5, 0.0, 0.2]
    X_WG[:3, 3] = [0.49, 0.0, 0.2]                       # 1 cm short in x
    state = integrator.step(np.zeros(12), X_WG, X_WD, 0.002)   # a new goal: reset, then integrate
    assert np.allclose(state[3:6], [0.01 * 0.002, 0, 0]) and np.allclose(state[6:9], X_WD[:3, 3])
    assert np.allclose(integrator.bias(state)[3], 300.0 * 0.01 * 0.002)
    X_WG[:3, 3] = [0.455, 0.0, 0.2]                      # 4.5 cm away: outside its radius, no integration
    assert np.allclose(integrator.step(state, X_WG, X_WD, 0.002), state)
    X_WG[:3, 3] = [0.40, 0.0, 0.2]                       # 10 cm off (pushed away): the integral lets go
    assert np.allclose(integrator.step(state, X_WG, X_WD, 0.002)[:6], 0.0)


def test_payload_observer_learns_a_held_weight_and_its_moment_and_lets_go_on_support_from_below():
    from handover_drake.rmp.command import PayloadObserver

    observer = PayloadObserver(time_constant_s=0.15)
    rng = np.random.default_rng(1)
    M = np.diag([3.0, 3.0, 1.5, 0.2, 0.2, 0.1])
    J_G = rng.normal(size=(6, 6))
    qdd_cmd = rng.normal(size=6)

    def run(true_support, seconds=1.0, state=None):
        state = observer.initial_state() if state is None else state
        for _ in range(int(seconds / 0.002)):
            missing = true_support - observer.support_wrench_W(state)
            qdd = qdd_cmd - np.linalg.solve(M, J_G.T @ missing)          # the arm falls short by the missing support
            state = observer.step(state, M, J_G, qdd_cmd, qdd, 0.002)
        return state

    drill = np.array([0.3, -0.2, 0.0, 0.0, 0.0, 0.9 * 9.81])          # 0.9 kg, 3-4 cm off the grasp frame
    state = run(drill)
    assert np.allclose(state, [0.9, 0.3, -0.2], atol=0.01)
    assert np.allclose(run(np.zeros(6), state=state), 0.0, atol=0.01)   # the person takes its weight: back to 0
    table = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -20.0])                   # pressed on the table: pushes up
    assert np.allclose(run(table), 0.0)                                   # never a negative payload


def test_the_compiled_integrator_and_payload_steps_match_their_numpy_references():
    from scipy.spatial.transform import Rotation

    from handover_drake.rmp.command import GoalIntegrator, PayloadObserver

    rng = np.random.default_rng(3)
    integrator, observer = GoalIntegrator(), PayloadObserver()
    worst, inside = 0.0, 0
    for trial in range(200):
        X_WD, X_WG = np.eye(4), np.eye(4)
        X_WD[:3, :3] = Rotation.random(random_state=trial).as_matrix()
        X_WD[:3, 3] = rng.normal(0, 0.3, 3)
        turn = np.pi - 1e-4 if trial % 20 == 0 else rng.uniform(0, 0.5)       # half turns: the scipy axis
        X_WG[:3, :3] = X_WD[:3, :3] @ Rotation.from_rotvec(turn * Rotation.random(random_state=500 + trial)
                                                           .apply([1.0, 0, 0])).as_matrix()
        X_WG[:3, 3] = X_WD[:3, 3] + rng.normal(0, 0.04, 3)
        state = np.concatenate([rng.normal(0, 0.01, 6), X_WD[:3, 3] if trial % 2 else rng.normal(0, 1, 3),
                                np.zeros(3)])
        new, reference = integrator.step(state, X_WG, X_WD, 0.002), integrator.step_reference(state, X_WG, X_WD, 0.002)
        inside += bool(np.any(new[:6] != 0) and np.any(new[:6] != state[:6]))
        worst = max(worst, float(np.abs(new - reference).max()))
        M, J = rng.normal(0, 1, (6, 6)), rng.normal(0, 1, (6, 6))
        args = (rng.uniform(0, 1, 3), M @ M.T, J, rng.normal(0, 1, 6), rng.normal(0, 1, 6), 0.002)
        worst = max(worst, float(np.abs(observer.step(*args) - observer.step_reference(*args)).max()))
    assert inside > 20 and worst < 1e-12
