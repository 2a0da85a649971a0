"""The RMP controller's 500 Hz step in one compiled call (`RmpController.torques` is the same in Python).

The arm's snapshot (`arm_model._kinematics`), the payload observer (`kernels.payload_step`), the integral's
bias, the tree (`kernels.resolve`), the jerk limit and the integrator (`kernels.integrator_step`), composed
as `RmpController.torques` composes them; only the mass matrix (before) and the inverse dynamics (after)
stay with the plant. One call instead of the four kernels and their Python between (0.3 -> 0.15 ms a step).
"""

from __future__ import annotations

import numba
import numpy as np

from handover_drake.arm_model import _kinematics, place_fingers
from handover_drake.rmp.kernels import (
    PARAMETERS,
    integrator_step,
    payload_step,
    resolve,
)


@numba.njit(cache=True)
def step(q, v, X_WD, centres, radii, is_person, q_ref, ref_kind, integral, last_qdd, observer, M, opening_m,
         X_W0, X_6G, joint, p_J, p_G, fingers, sides, outside, stroke_m, radius, lower, upper, cap, P, integrator,
         payload, dt, max_jerk):  # pragma: no cover
    """(qdd, clearances, new integral, payload state, J_G^T w (the payload's support torques), ok). `integrator`:
    GoalIntegrator's (gain, radius, angle, max accel); `payload`: PayloadObserver's (time constant, max kg, max
    offset, gravity). `observer`: last velocity and payload state, NaN at the start (no estimate, `M` unused).
    `opening_m` (NaN: fully open) places the finger spheres (`arm_model.place_fingers`, `ArmModel.fingers`).
    ok False: a rotation error within 1e-3 rad of a half turn, for the Python step (scipy's axis)."""
    n = len(q)
    p_J, p_G = place_fingers(p_J, p_G, X_6G, opening_m, fingers, sides, outside, stroke_m)
    X_WG, J_G, bias_G, p_W, v_W, J, bias = _kinematics(q, v, X_W0, X_6G, joint, p_J)
    V_WG = J_G @ v
    estimate = np.zeros(3)
    if np.all(np.isfinite(observer)):
        estimate = payload_step(observer[n:], M, J_G, last_qdd, (v - observer[:n]) / dt, dt, payload[0], payload[1],
                                payload[2], payload[3])
    goal_bias = np.minimum(np.maximum(integrator[0] * integral[:6], -integrator[3]), integrator[3])
    qdd, clearance = resolve(q, v, X_WG, V_WG, J_G, bias_G, np.full(3, np.nan), X_WD, q_ref, ref_kind, goal_bias,
                             p_W, v_W, J, bias, radius, p_G, centres, radii, is_person, lower, upper, cap, P)
    new_integral = integrator_step(integral, X_WG, X_WD, dt, integrator[0], integrator[1], integrator[2],
                                   integrator[3])
    if np.isnan(qdd[0]) or np.isnan(new_integral[0]):
        return qdd, clearance, new_integral, estimate, np.zeros(n), False
    room = max_jerk * dt
    qdd = last_qdd + np.minimum(np.maximum(qdd - last_qdd, -room), room)
    wrench = np.array([estimate[1], estimate[2], 0.0, 0.0, 0.0, estimate[0] * payload[3]])
    return qdd, clearance, new_integral, estimate, np.ascontiguousarray(J_G.T) @ wrench, True


def warm_up() -> None:
    """`step` once on a small arm (compiled, or loaded from the cache): `grasping.kernels.compile_kernels`."""
    n, count = 6, 2
    X = np.eye(4)
    vector = np.zeros(n)
    step(vector, vector, X, np.ones((1, 3)), np.full(1, 0.1), np.zeros(1, np.bool_), vector, 1, np.zeros(12), vector,
         np.full(n + 3, np.nan), np.eye(n), 0.05, X, X, np.full(count, 6, np.int64), np.zeros((count, 3)),
         np.array([[np.nan] * 3, [0.0, 0.0, 0.1]]), np.array([1], np.int64), np.ones(1), np.zeros(1), 0.085,
         np.full(count, 0.05), np.full(n, -6.0), np.full(n, 6.0),
         np.full(n, 2.0), np.ones(len(PARAMETERS)), np.array([300.0, 0.06, 0.3, 8.0]), np.array([0.15, 1.5, 0.15, 9.81]), 0.002,
         150.0)
