"""The RMP tree's per-step arithmetic compiled (numba): `policy.HandoverPolicy` resolves it here at 500 Hz.

The same leaves, pullbacks, resolve and safety net as `policy.HandoverPolicy.reference` (numpy, the
reference the tests hold this to): the leaves' laws are `leaves.py`'s, the distance maps `taskmaps.py`'s,
in the same order of summation. The numpy tree spent about 0.65 ms a step in array overhead on 6 x 6
matrices (the whole controller step 0.95 ms, the physics beside it 1 ms): the episode ran at half of
realtime. Compiled as the planner's kernels are (`grasping.kernels`), cached beside the module.
"""

from __future__ import annotations

import numba
import numpy as np

# The policy's settings as one array, in this order (`policy_parameters`).
PARAMETERS = (
    "goal.gain", "goal.damping", "goal.softness_m", "goal.weight",
    "orientation.gain", "orientation.damping", "orientation.softness_rad", "orientation.weight",
    "table.influence_m", "table.gain", "table.length_scale_m", "table.damping", "table.weight",
    "person.influence_m", "person.gain", "person.length_scale_m", "person.damping", "person.weight",
    "objects.influence_m", "objects.gain", "objects.length_scale_m", "objects.damping", "objects.weight",
    "table_normal.0", "table_normal.1", "table_normal.2", "table_height_m", "max_floor_drop_m",
    "goal_neighbour_m", "approach_corridor_m",
    "configuration.gain", "configuration.damping", "configuration.softness_m", "configuration.weight",
    "blend_rad", "posture_weight", "blend_floor", "velocity_horizon_s", "max_joint_jerk_rad_s3",
    "max_joint_accel_rad_s2",
    "joint_limits.gain", "joint_limits.length_scale_rad", "joint_limits.damping", "joint_limits.weight",
    "velocity_cap.onset", "velocity_cap.gain", "velocity_cap.weight",
)
_P = {name: k for k, name in enumerate(PARAMETERS)}
GOAL, ORIENTATION, TABLE, PERSON, OBJECTS = _P["goal.gain"], _P["orientation.gain"], _P["table.influence_m"], \
    _P["person.influence_m"], _P["objects.influence_m"]
NORMAL, CONFIGURATION, BLEND, LIMITS, CAP = _P["table_normal.0"], _P["configuration.gain"], _P["blend_rad"], \
    _P["joint_limits.gain"], _P["velocity_cap.onset"]
PINV_RCOND = 1e-9             # `core.PINV_RCOND`


def policy_parameters(config, joint_limits, velocity_cap) -> np.ndarray:
    """The flat settings array the kernel reads (`PARAMETERS`), from a `PolicyConfig` and its joint leaves."""
    c = config
    values = []
    for leaf in (c.goal,):
        values += [leaf.gain, leaf.damping, leaf.softness_m, leaf.weight]
    values += [c.orientation.gain, c.orientation.damping, c.orientation.softness_rad, c.orientation.weight]
    for leaf in (c.table, c.person, c.objects):
        values += [leaf.influence_m, leaf.gain, leaf.length_scale_m, leaf.damping, leaf.weight]
    values += [*c.table_normal, c.table_height_m, c.max_floor_drop_m, c.goal_neighbour_m, c.approach_corridor_m]
    values += [c.configuration.gain, c.configuration.damping, c.configuration.softness_m, c.configuration.weight]
    values += [c.blend_rad, c.posture_weight, c.blend_floor, c.velocity_horizon_s, c.max_joint_jerk_rad_s3,
               c.max_joint_accel_rad_s2]
    values += [joint_limits.gain, joint_limits.length_scale_rad, joint_limits.damping, joint_limits.weight]
    values += [velocity_cap.onset, velocity_cap.gain, velocity_cap.weight]
    assert len(values) == len(PARAMETERS)
    return np.array(values, float)


@numba.njit(cache=True)
def _dot(a, b):   # pragma: no cover (compiled)
    """a . b of two 3-vectors, summed in `np.sum`'s order."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit(cache=True)
def _distance(a, b):   # pragma: no cover (compiled)
    """|a - b| of two 3-vectors."""
    return np.sqrt((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 + (a[2] - b[2]) ** 2)


@numba.njit(cache=True)
def _soft_normalize(v, c):   # pragma: no cover (compiled)
    z = np.sqrt(np.sum(v * v))
    return v / (z + c * np.log1p(np.exp(-2.0 * c * z)))


@numba.njit(cache=True)
def _attractor(x, xd, goal, P, at):   # pragma: no cover (compiled)
    """`leaves.GoalAttractor` with (gain, damping, softness, weight) at P[at:at + 4]: f (its metric is weight I)."""
    return P[at] * _soft_normalize(goal - x, P[at + 2]) - P[at + 1] * xd


@numba.njit(cache=True)
def _pulled(f, weight, J, Jdot_qdot, M, h):   # pragma: no cover (compiled)
    """`core.pullback` of (f, weight I) through J, added to (M, h)."""
    JT_A = np.ascontiguousarray(J.T) * weight
    M += JT_A @ np.ascontiguousarray(J)
    h += JT_A @ (f - Jdot_qdot)


@numba.njit(cache=True)
def _diagonal(f, a, M, h):   # pragma: no cover (compiled)
    """A joint-space RMP (f, diag(a)) added to (M, h)."""
    for i in range(len(f)):
        M[i, i] += a[i]
        h[i] += a[i] * f[i]


@numba.njit(cache=True)
def _distances(d, d_dot, P, at):   # pragma: no cover (compiled)
    """`leaves.DistanceAvoidance.batch` with (influence, gain, length, damping, weight) at P[at:at + 5]."""
    f, a = np.zeros(len(d)), np.zeros(len(d))
    for k in range(len(d)):
        if d[k] < P[at]:
            f[k] = P[at + 1] * np.exp(-d[k] / P[at + 2]) - P[at + 3] * min(d_dot[k], 0.0)
            a[k] = P[at + 4] * (1.0 - d[k] / P[at]) ** 2
    return f, a


@numba.njit(cache=True)
def _pull_scalars(J_d, Jdot_qdot, f, a, M, h):   # pragma: no cover (compiled)
    """`policy._pull_scalars` added to (M, h)."""
    weighted = J_d * a.reshape(-1, 1)
    WT = np.ascontiguousarray(weighted.T)
    M += WT @ J_d
    h += WT @ (f - Jdot_qdot)


@numba.njit(cache=True)
def _table(p_W, v_W, J, bias, radius, gripper, at_goal, X_WD, P, M, h):   # pragma: no cover (compiled)
    """The table's leaf (`policy._avoidance`): its floor lowered under a gripper sphere's place at the goal."""
    normal = P[NORMAL:NORMAL + 3].copy()
    height = P[NORMAL + 3]
    count, n = p_W.shape[0], J.shape[2]
    floor = np.full(count, height)
    if np.sum(X_WD[:3, 3] * normal) > height:
        for i in range(count):
            if gripper[i]:
                floor[i] = min(max(_dot(at_goal[i], normal) - radius[i] - P[TABLE], height - P[NORMAL + 4]),
                               height)
    d, d_dot, J_d, Jdot = np.empty(count), np.empty(count), np.empty((count, n)), np.empty(count)
    for i in range(count):
        d[i] = _dot(p_W[i], normal) - floor[i] - radius[i]
        d_dot[i] = _dot(v_W[i], normal)
        Jdot[i] = _dot(bias[i], normal)
        for j in range(n):
            J_d[i, j] = normal[0] * J[i, 0, j] + normal[1] * J[i, 1, j] + normal[2] * J[i, 2, j]
    f, a = _distances(d, d_dot, P, TABLE)
    _pull_scalars(J_d, Jdot, f, a, M, h)
    clearance = np.inf
    for i in range(count):
        if radius[i] > 0:
            clearance = min(clearance, _dot(p_W[i], normal) - height - radius[i])
    return clearance


@numba.njit(cache=True)
def _spheres(p_W, v_W, J, bias, radius, pairs_p, pairs_k, centres, radii, P, at, M, h):   # pragma: no cover
    """One sphere leaf (`taskmaps.to_sphere`, `leaves.DistanceAvoidance`) over the pairs, added to (M, h)."""
    count, n = len(pairs_p), J.shape[2]
    d, d_dot, J_d, Jdot = np.empty(count), np.empty(count), np.empty((count, n)), np.empty(count)
    u = np.empty(3)
    for m in range(count):
        p, k = pairs_p[m], pairs_k[m]
        length = max(_distance(p_W[p], centres[k]), 1e-9)
        for r in range(3):
            u[r] = (p_W[p, r] - centres[k, r]) / length
        d_dot[m] = _dot(u, v_W[p])
        curvature = (_dot(v_W[p], v_W[p]) - d_dot[m] ** 2) / length
        d[m] = length - (radii[k] + radius[p])
        for j in range(n):
            J_d[m, j] = u[0] * J[p, 0, j] + u[1] * J[p, 1, j] + u[2] * J[p, 2, j]
        Jdot[m] = _dot(u, bias[p]) + curvature
    f, a = _distances(d, d_dot, P, at)
    _pull_scalars(J_d, Jdot, f, a, M, h)


@numba.njit(cache=True)
def avoidance(p_W, v_W, J, bias, radius, p_G, X_WD, centres, radii, is_person, P):   # pragma: no cover
    """`policy._avoidance`: (M, h, clearance to the table, the person, the objects)."""
    count, n, K = p_W.shape[0], J.shape[2], centres.shape[0]
    M, h = np.zeros((n, n)), np.zeros(n)
    gripper = ~np.isnan(p_G[:, 0])
    at_goal = np.full((count, 3), np.nan)
    for i in range(count):
        if gripper[i]:
            for j in range(3):
                at_goal[i, j] = X_WD[j, 0] * p_G[i, 0] + X_WD[j, 1] * p_G[i, 1] + X_WD[j, 2] * p_G[i, 2] + X_WD[j, 3]
    clearance = np.full(3, np.inf)
    clearance[0] = _table(p_W, v_W, J, bias, radius, gripper, at_goal, X_WD, P, M, h)
    if K == 0:
        return M, h, clearance
    arriving = _distance(at_goal[count - 1], p_W[count - 1]) < P[NORMAL + 6]
    gaps, considered = np.empty((count, K)), np.ones((count, K), np.bool_)
    for i in range(count):
        for k in range(K):
            gaps[i, k] = _distance(p_W[i], centres[k]) - radii[k] - radius[i]
            if gripper[i] and arriving and not is_person[k] \
                    and _distance(at_goal[i], centres[k]) - radii[k] - radius[i] < P[NORMAL + 5]:
                considered[i, k] = False
    for kind, at in ((1, PERSON), (2, OBJECTS)):
        person = kind == 1
        chosen = 0
        for i in range(count):
            for k in range(K):
                if considered[i, k] and is_person[k] == person:
                    clearance[kind] = min(clearance[kind], gaps[i, k])
                    chosen += gaps[i, k] < P[at]
        if chosen == 0:
            continue
        pairs_p, pairs_k, m = np.empty(chosen, np.int64), np.empty(chosen, np.int64), 0
        for i in range(count):
            for k in range(K):
                if considered[i, k] and is_person[k] == person and gaps[i, k] < P[at]:
                    pairs_p[m], pairs_k[m] = i, k
                    m += 1
        _spheres(p_W, v_W, J, bias, radius, pairs_p, pairs_k, centres, radii, P, at, M, h)
    return M, h, clearance


@numba.njit(cache=True)
def rotation_error(R_WD, R_WG):   # pragma: no cover (compiled)
    """`leaves.rotation_error`, NaN within 1e-3 rad of a half turn (where it takes the axis from scipy)."""
    R = R_WD @ np.ascontiguousarray(R_WG.T)
    cos = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0)
    angle = np.arccos(cos)
    axis_sin = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return axis_sin
    if np.pi - angle < 1e-3:
        return np.full(3, np.nan)
    return axis_sin * angle / np.sin(angle)


@numba.njit(cache=True)
def hermitian_pinv(A, rcond):   # pragma: no cover (compiled)
    """numpy's `pinv(A, rcond, hermitian=True)`: by the eigendecomposition, |eigenvalues| as singular values."""
    s, u = np.linalg.eigh(A)
    sign = np.sign(s)
    s = np.abs(s)
    order = np.argsort(s)[::-1]
    s, sign, u = s[order], sign[order], np.ascontiguousarray(u[:, order])
    cutoff = rcond * s.max()
    inverse = np.where(s > cutoff, 1.0 / np.where(s > cutoff, s, 1.0), 0.0)
    vt = np.ascontiguousarray((u * sign).T)
    return np.ascontiguousarray(vt.T) @ (inverse.reshape(-1, 1) * np.ascontiguousarray(u.T))


@numba.njit(cache=True)
def resolve(q, v, X_WG, V_WG, J_G, bias_G, error, X_WD, q_ref, ref_kind, goal_bias,
            p_W, v_W, J, bias, radius, p_G, centres, radii, is_person, lower, upper, cap, P):   # pragma: no cover
    """`policy.HandoverPolicy.reference`'s tree: (qdd, clearances; both NaN where the rotation error is near a
    half turn and `error`, the rotation error given, is NaN). `ref_kind`: 1 `q_ref` is the goal's IK solution
    (the configuration attractor, and the task leaves' blend), 2 the rest posture, 0 neither."""
    n = len(q)
    if np.isnan(error[0]):
        error = rotation_error(np.ascontiguousarray(X_WD[:3, :3]), np.ascontiguousarray(X_WG[:3, :3]))
        if np.isnan(error[0]):
            return np.full(n, np.nan), np.full(3, np.nan)
    blend = 1.0
    if ref_kind == 1:
        blend = max(P[BLEND + 2], np.exp(-np.sum((q - q_ref) ** 2) / P[BLEND] ** 2))
    M, h = np.zeros((n, n)), np.zeros(n)
    J_rot, J_pos = np.ascontiguousarray(J_G[:3]), np.ascontiguousarray(J_G[3:])
    goal = _attractor(X_WG[:3, 3].copy(), V_WG[3:], X_WD[:3, 3].copy(), P, GOAL)
    _pulled(goal + goal_bias[3:], blend * P[GOAL + 3], J_pos, bias_G[3:], M, h)
    omega = V_WG[:3].copy()
    orientation = P[ORIENTATION] * _soft_normalize(error, P[ORIENTATION + 2]) - P[ORIENTATION + 1] * omega
    _pulled(orientation + goal_bias[:3], blend * P[ORIENTATION + 3], J_rot, bias_G[:3], M, h)
    b_lo = np.exp(-(q - lower) / P[LIMITS + 1])
    b_hi = np.exp(-(upper - q) / P[LIMITS + 1])
    _diagonal(P[LIMITS] * (b_lo - b_hi) - P[LIMITS + 2] * (b_lo + b_hi) * v, P[LIMITS + 3] * (b_lo + b_hi), M, h)
    onset = P[CAP]
    active = np.maximum((np.abs(v) / cap - onset) / (1.0 - onset), 0.0)
    _diagonal(-P[CAP + 1] * (v - onset * cap * np.sign(v)) * (active > 0), P[CAP + 2] * active ** 2, M, h)
    if ref_kind:
        weight = P[CONFIGURATION + 3] if ref_kind == 1 else P[BLEND + 1]
        _diagonal(_attractor(q, v, q_ref, P, CONFIGURATION), np.full(n, weight), M, h)
    M_avoid, h_avoid, clearance = avoidance(p_W, v_W, J, bias, radius, p_G, X_WD, centres, radii, is_person, P)
    qdd = hermitian_pinv(M + M_avoid, PINV_RCOND) @ (h + h_avoid)
    # The safety net (`policy.HandoverPolicy.reference`).
    horizon, unwind, top = P[BLEND + 3], 2.0 * P[BLEND + 4], P[BLEND + 5]
    for i in range(n):
        high = min(min((cap[i] - v[i]) / horizon, np.sqrt(unwind * max(cap[i] - v[i], 0.0))), top)
        low = max(max((-cap[i] - v[i]) / horizon, -np.sqrt(unwind * max(cap[i] + v[i], 0.0))), -top)
        qdd[i] = min(max(qdd[i], min(low, high)), max(low, high))
    return qdd, clearance


@numba.njit(cache=True)
def integrator_step(state, X_WG, X_WD, dt, gain, radius_m, angle_rad, max_accel):   # pragma: no cover
    """`command.GoalIntegrator.step` (NaN: the rotation error within 1e-3 rad of a half turn, for scipy)."""
    new = state.copy()
    goal = X_WD[:3, 3]
    if np.sqrt(np.sum((goal - state[6:9]) ** 2)) > 1e-6:
        new[:6] = 0.0
        new[6:9] = goal
    e_p = goal - X_WG[:3, 3]
    e_r = rotation_error(np.ascontiguousarray(X_WD[:3, :3]), np.ascontiguousarray(X_WG[:3, :3]))
    if np.isnan(e_r[0]):
        return np.full(len(state), np.nan)
    distance, angle = np.sqrt(np.sum(e_p * e_p)), np.sqrt(np.sum(e_r * e_r))
    if distance < radius_m and angle < angle_rad:
        limit = max_accel / gain
        for k in range(3):
            new[k] = min(max(new[k] + e_r[k] * dt, -limit), limit)
            new[3 + k] = min(max(new[3 + k] + e_p[k] * dt, -limit), limit)
    elif distance > 2 * radius_m or angle > 2 * angle_rad:
        new[:6] = 0.0
    return new


@numba.njit(cache=True)
def payload_step(state, M, J_G, qdd_commanded, qdd_measured, dt, time_constant_s, max_kg, max_offset_m,
                 gravity):   # pragma: no cover (compiled)
    """`command.PayloadObserver.step`: the support still missing, r = (J_G^T)^+ M (qdd_cmd - qdd), filtered."""
    residual = M @ (qdd_commanded - qdd_measured)
    JT = np.ascontiguousarray(J_G.T)
    r = np.linalg.lstsq(JT, residual, np.finfo(np.float64).eps * max(JT.shape[0], JT.shape[1]))[0]
    alpha = min(dt / time_constant_s, 1.0)
    mass = min(max(state[0] + alpha * r[5] / gravity, 0.0), max_kg)
    limit = mass * gravity * max_offset_m
    out = np.empty(3)
    out[0] = mass
    for k in range(2):
        out[1 + k] = min(max(state[1 + k] + alpha * r[k], -limit), limit)
    return out


def warm_up() -> None:
    """`resolve` once on a small arm (compiled, or loaded from the cache): `grasping.kernels.compile_kernels`."""
    n, count = 6, 2
    spheres = (np.zeros((count, 3)), np.zeros((count, 3)), np.zeros((count, 3, n)), np.zeros((count, 3)),
               np.full(count, 0.05), np.array([[np.nan] * 3, [0.0, 0.0, 0.1]]))
    X = np.eye(4)
    resolve(np.zeros(n), np.zeros(n), X, np.zeros(6), np.ones((6, n)), np.zeros(6), np.full(3, np.nan), X,
            np.zeros(n), 1, np.zeros(6), *spheres, np.ones((1, 3)), np.full(1, 0.1), np.zeros(1, np.bool_),
            np.full(n, -6.0), np.full(n, 6.0), np.full(n, 2.0), np.ones(len(PARAMETERS)))
    integrator_step(np.zeros(12), X, X, 0.002, 300.0, 0.06, 0.3, 8.0)
    payload_step(np.zeros(3), np.eye(n), np.eye(n), np.zeros(n), np.zeros(n), 0.002, 0.15, 1.5, 0.15, 9.81)
