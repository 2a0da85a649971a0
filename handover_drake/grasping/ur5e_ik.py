"""UR5e kinematics in closed form: forward kinematics and all (up to 8) inverse solutions.

The published DH table (d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997,
d6 0.0996), frames as UR's controller: the `base` frame to `tool0`. The inverse
follows the standard geometric solution for this arm family (shoulder from the
wrist centre, wrist 2 and 3 from the tool axes, the elbow as a planar two-link
problem): compiled by numba (`inverse`, `within_limits`, `points_many`), each beside its numpy reference
(`inverse_numpy`, `within_limits_numpy`, `frames_many`).
"""

from __future__ import annotations

import numba
import numpy as np

D = np.array([0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996])
A = np.array([0.0, -0.425, -0.3922, 0.0, 0.0, 0.0])
ALPHA = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
JOINT_LIMITS = np.array([2 * np.pi, 2 * np.pi, np.pi, 2 * np.pi, 2 * np.pi, 2 * np.pi])
# For planning: an elbow folded past ~150 degrees brings the gripper into the upper arm
# (measured in the simulator: contact at 164 degrees), so plans keep it within 2.75 rad.
PLANNING_LIMITS = np.array([2 * np.pi, 2 * np.pi, 2.75, 2 * np.pi, 2 * np.pi, 2 * np.pi])


_CA, _SA = np.cos(ALPHA), np.sin(ALPHA)


def dh(i: int, theta: float) -> np.ndarray:
    """Transform of DH frame i in frame i-1."""
    c, s = np.cos(theta), np.sin(theta)
    ca, sa = _CA[i], _SA[i]
    return np.array([[c, -s * ca, s * sa, A[i] * c], [s, c * ca, -c * sa, A[i] * s],
                     [0.0, sa, ca, D[i]], [0.0, 0.0, 0.0, 1.0]])


def forward(q) -> np.ndarray:
    """X_base_tool0 (4 x 4) for joint angles q."""
    X = np.eye(4)
    for i in range(6):
        X = X @ dh(i, q[i])
    return X


def forward_many(Q: np.ndarray) -> np.ndarray:
    """X_base_tool0 (k, 4, 4) for k rows of joint angles at once (`forward`, batched)."""
    return frames_many(Q)[:, 6]


def frames_many(Q: np.ndarray) -> np.ndarray:
    """Every DH frame in `base`, (k, 7, 4, 4), for k rows of joint angles: frame 0 (the base itself) to
    frame 6 (tool0); frame i moves with joint i."""
    Q = np.asarray(Q, float).reshape(-1, 6)
    frames = np.empty((len(Q), 7, 4, 4))
    frames[:, 0] = np.eye(4)
    X = np.broadcast_to(np.eye(4), (len(Q), 4, 4))
    for i in range(6):
        X = X @ _dh_many(i, Q[:, i])
        frames[:, i + 1] = X
    return frames


def _dh_many(i: int, theta) -> np.ndarray:
    """`dh` for an array of angles, (..., 4, 4): the constant part plus cos and sin times theirs (the same
    products as `dh`'s entries, bit for bit but the sign of a zero; a fifth of the time of filling each)."""
    theta = np.asarray(theta, float)
    constant, with_cos, with_sin = _DH_PARTS[i]
    return constant + np.cos(theta)[..., None, None] * with_cos + np.sin(theta)[..., None, None] * with_sin


def _dh_parts(i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`dh(i, theta)` = constant + cos(theta) with_cos + sin(theta) with_sin."""
    constant = np.zeros((4, 4))
    constant[2, 1], constant[2, 2], constant[2, 3], constant[3, 3] = _SA[i], _CA[i], D[i], 1.0
    with_cos = np.zeros((4, 4))
    with_cos[0, 0], with_cos[0, 3], with_cos[1, 1], with_cos[1, 2] = 1.0, A[i], _CA[i], -_SA[i]
    with_sin = np.zeros((4, 4))
    with_sin[0, 1], with_sin[0, 2], with_sin[1, 0], with_sin[1, 3] = -_CA[i], _SA[i], 1.0, A[i]
    return constant, with_cos, with_sin


_DH_PARTS = [_dh_parts(i) for i in range(6)]


@numba.njit(cache=True)
def _dh_one(i, theta):   # pragma: no cover (compiled)
    """`dh`, compiled."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s * _CA[i], s * _SA[i], A[i] * c], [s, c * _CA[i], -c * _SA[i], A[i] * s],
                     [0.0, _SA[i], _CA[i], D[i]], [0.0, 0.0, 0.0, 1.0]])


def points_many(Q: np.ndarray, joint: np.ndarray, p_J: np.ndarray) -> np.ndarray:
    """(k, n, 3) in `base`: n points, each fixed in DH frame `joint[i]` (0 the base, 6 tool0) at `p_J[i]`, for k
    rows of joint angles: `frames_many`'s chain, compiled (the planner's self-collision checks take thousands
    of small batches a plan, where numpy's per-call overhead was most of the cost)."""
    return _points_many(np.ascontiguousarray(np.asarray(Q, float).reshape(-1, 6)), np.asarray(joint, np.int64),
                        np.ascontiguousarray(p_J, dtype=float))


@numba.njit(cache=True)
def _points_many(Q, joint, p_J):   # pragma: no cover (compiled)
    out = np.empty((Q.shape[0], p_J.shape[0], 3))
    frames = np.empty((7, 4, 4))
    for k in range(Q.shape[0]):
        frames[0] = np.eye(4)
        for i in range(6):
            T = _dh_one(i, Q[k, i])
            for r in range(4):
                for col in range(4):
                    frames[i + 1, r, col] = frames[i, r, 0] * T[0, col] + frames[i, r, 1] * T[1, col] \
                        + frames[i, r, 2] * T[2, col] + frames[i, r, 3] * T[3, col]
        for m in range(p_J.shape[0]):
            F = frames[joint[m]]
            for r in range(3):
                out[k, m, r] = F[r, 0] * p_J[m, 0] + F[r, 1] * p_J[m, 1] + F[r, 2] * p_J[m, 2] + F[r, 3]
    return out


def _rigid_inverse_many(X: np.ndarray) -> np.ndarray:
    """The inverses of (..., 4, 4) rigid transforms (rotations transposed), without a general inversion."""
    inv = np.zeros(X.shape)
    inv[..., 3, 3] = 1.0
    RT = np.swapaxes(X[..., :3, :3], -1, -2)
    inv[..., :3, :3] = RT
    inv[..., :3, 3] = -(RT @ X[..., :3, 3:])[..., 0]
    return inv


def inverse(X_BT: np.ndarray) -> list[np.ndarray]:
    """All joint solutions (angles wrapped to [-pi, pi)) reaching X_base_tool0; empty if out of reach.

    The shoulder's two angles, then each one's two wrist-2 angles, then each of those's two elbows, in that
    order; each checked by forward kinematics (np.allclose(atol=1e-6) with the pose asked for). Compiled
    (`_inverse`); `inverse_numpy` is the same solution in numpy, which the tests hold it to.
    """
    Q, count = _inverse(np.ascontiguousarray(np.asarray(X_BT, float)))
    return list(Q[:count])


@numba.njit(cache=True)
def _rigid_inverse_one(X):   # pragma: no cover (compiled)
    inv = np.zeros((4, 4))
    inv[3, 3] = 1.0
    for r in range(3):
        for c in range(3):
            inv[r, c] = X[c, r]
        inv[r, 3] = -(X[0, r] * X[0, 3] + X[1, r] * X[1, 3] + X[2, r] * X[2, 3])
    return inv


@numba.njit(cache=True)
def _inverse(X):   # pragma: no cover (compiled)
    Q = np.empty((8, 6))
    count = 0
    p05 = X[:, 3] - D[5] * X[:, 2]
    radius = np.hypot(p05[0], p05[1])
    if radius < abs(D[3]):
        return Q, 0
    psi = np.arctan2(p05[1], p05[0])
    phi = np.arccos(min(max(D[3] / radius, -1.0), 1.0))
    for q1 in (psi + phi + np.pi / 2, psi - phi + np.pi / 2):
        s1, c1 = np.sin(q1), np.cos(q1)
        cos5 = (X[0, 3] * s1 - X[1, 3] * c1 - D[3]) / D[5]
        if abs(cos5) > 1.0 + 1e-9:
            continue
        a5 = np.arccos(min(max(cos5, -1.0), 1.0))
        for q5 in (a5, -a5):
            s5 = np.sin(q5)
            if abs(s5) < 1e-9:
                q6 = 0.0                                   # wrist singularity: q6 is free; pick 0
            else:
                q6 = np.arctan2((-X[0, 1] * s1 + X[1, 1] * c1) / s5, (X[0, 0] * s1 - X[1, 0] * c1) / s5)
            X14 = _rigid_inverse_one(_dh_one(0, q1)) @ X @ _rigid_inverse_one(_dh_one(4, q5) @ _dh_one(5, q6))
            x = -D[3] * X14[0, 1] + X14[0, 3]
            y = -D[3] * X14[1, 1] + X14[1, 3]
            cos3 = (x * x + y * y - A[1] ** 2 - A[2] ** 2) / (2 * A[1] * A[2])
            if abs(cos3) > 1.0 + 1e-9:
                continue
            a3 = np.arccos(min(max(cos3, -1.0), 1.0))
            for q3 in (a3, -a3):
                q2 = np.arctan2(y, x) - np.arctan2(A[2] * np.sin(q3), A[1] + A[2] * np.cos(q3))
                X34 = _rigid_inverse_one(_dh_one(1, q2) @ _dh_one(2, q3)) @ X14
                q4 = np.arctan2(X34[1, 0], X34[0, 0])
                q = np.array([q1, q2, q3, q4, q5, q6])
                q = (q + np.pi) % (2 * np.pi) - np.pi
                F = np.eye(4)
                for i in range(6):
                    F = F @ _dh_one(i, q[i])
                if np.all(np.abs(F - X) <= 1e-6 + 1e-5 * np.abs(X)):
                    Q[count] = q
                    count += 1
    return Q, count


def inverse_numpy(X_BT: np.ndarray) -> list[np.ndarray]:
    """`inverse` in numpy, one array per step over the branches (the reference the compiled one is held to).

    The shoulder's two angles, then each one's two wrist-2 angles, then each of those's two elbows, as
    arrays (one branch a row, in that order); the same operations as one branch at a time, bit for bit
    (20,000 random poses), in 60 % of the time.
    """
    X = np.asarray(X_BT, float)
    p05 = X @ np.array([0.0, 0.0, -D[5], 1.0])
    radius = np.hypot(p05[0], p05[1])
    if radius < abs(D[3]):
        return []
    psi = np.arctan2(p05[1], p05[0])
    phi = np.arccos(np.clip(D[3] / radius, -1.0, 1.0))
    q1 = np.array([psi + phi + np.pi / 2, psi - phi + np.pi / 2])
    s1, c1 = np.sin(q1), np.cos(q1)
    cos5 = (X[0, 3] * s1 - X[1, 3] * c1 - D[3]) / D[5]
    keep1 = np.abs(cos5) <= 1.0 + 1e-9
    if not keep1.any():
        return []
    q1, s1, c1, cos5 = q1[keep1], s1[keep1], c1[keep1], cos5[keep1]
    a5 = np.arccos(np.clip(cos5, -1, 1))
    q1, s1, c1 = np.repeat(q1, 2), np.repeat(s1, 2), np.repeat(c1, 2)
    q5 = np.stack([a5, -a5], axis=1).ravel()
    s5 = np.sin(q5)
    singular = np.abs(s5) < 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        q6 = np.where(singular, 0.0,                    # wrist singularity: q6 is free; pick 0
                      np.arctan2((-X[0, 1] * s1 + X[1, 1] * c1) / s5, (X[0, 0] * s1 - X[1, 0] * c1) / s5))
    X14 = _rigid_inverse_many(_dh_many(0, q1)) @ X @ _rigid_inverse_many(_dh_many(4, q5) @ _dh_many(5, q6))
    p13 = X14 @ np.array([0.0, -D[3], 0.0, 1.0])
    x, y = p13[:, 0], p13[:, 1]
    cos3 = (x * x + y * y - A[1] ** 2 - A[2] ** 2) / (2 * A[1] * A[2])
    keep3 = np.abs(cos3) <= 1.0 + 1e-9
    if not keep3.any():
        return []
    q1, q5, q6, X14, x, y, cos3 = (v[keep3] for v in (q1, q5, q6, X14, x, y, cos3))
    a3 = np.arccos(np.clip(cos3, -1, 1))
    q1, q5, q6, x, y = (np.repeat(v, 2) for v in (q1, q5, q6, x, y))
    X14 = np.repeat(X14, 2, axis=0)
    q3 = np.stack([a3, -a3], axis=1).ravel()
    q2 = np.arctan2(y, x) - np.arctan2(A[2] * np.sin(q3), A[1] + A[2] * np.cos(q3))
    X34 = _rigid_inverse_many(_dh_many(1, q2) @ _dh_many(2, q3)) @ X14
    q4 = np.arctan2(X34[:, 1, 0], X34[:, 0, 0])
    Q = (np.stack([q1, q2, q3, q4, q5, q6], axis=1) + np.pi) % (2 * np.pi) - np.pi
    # Each checked by forward kinematics (all at once): np.allclose(atol=1e-6) with the pose asked for.
    reached = np.all(np.abs(forward_many(Q) - X) <= 1e-6 + 1e-5 * np.abs(X), axis=(1, 2))
    return list(Q[reached])


def within_limits(solutions: list[np.ndarray], q_reference, limits: np.ndarray = JOINT_LIMITS) -> list[np.ndarray]:
    """Each solution turned to the one nearest `q_reference` that respects the limits (each joint may add
    2 pi turns), nearest first; solutions no turn brings within the limits are left out. Compiled
    (`within_limits_numpy` the reference, bit for bit)."""
    if not len(solutions):
        return []
    choice, order = _within_limits(np.ascontiguousarray(np.asarray(solutions, float).reshape(-1, 6)),
                                   np.asarray(q_reference, float).reshape(6), np.asarray(limits, float).reshape(6))
    return [choice[k] for k in order]


@numba.njit(cache=True)
def _within_limits(Q, reference, limits):   # pragma: no cover (compiled)
    choice = np.empty_like(Q)
    cost = np.empty(Q.shape[0])
    valid = np.ones(Q.shape[0], np.bool_)
    for k in range(Q.shape[0]):
        total = 0.0
        for j in range(6):
            best, pick = np.inf, np.nan
            for turn in (-2 * np.pi, 0.0, 2 * np.pi):
                option = Q[k, j] + turn if turn != 0.0 else Q[k, j]
                if abs(option) <= limits[j] + 1e-9 and abs(option - reference[j]) < best:
                    best, pick = abs(option - reference[j]), option
            choice[k, j] = pick
            if np.isnan(pick):
                valid[k] = False
            total += (pick - reference[j]) ** 2
        cost[k] = total
    order = np.argsort(cost, kind="mergesort")
    return choice, order[valid[order]]


def within_limits_numpy(solutions: list[np.ndarray], q_reference, limits: np.ndarray = JOINT_LIMITS) -> list[np.ndarray]:
    """`within_limits` in numpy (the reference the compiled one is held to)."""
    if not len(solutions):
        return []
    reference = np.asarray(q_reference, float)
    Q = np.asarray(solutions, float).reshape(-1, 6)
    options = np.stack([Q - 2 * np.pi, Q, Q + 2 * np.pi], axis=1)                  # (k, 3, 6)
    options = np.where(np.abs(options) <= limits + 1e-9, options, np.nan)
    distance = np.where(np.isnan(options), np.inf, np.abs(options - reference))
    pick = np.argmin(distance, axis=1)                                              # (k, 6)
    choice = np.take_along_axis(options, pick[:, None, :], axis=1)[:, 0]
    valid = ~np.isnan(choice).any(axis=1)
    cost = np.sum((choice - reference) ** 2, axis=1)
    order = [k for k in np.argsort(cost, kind="stable") if valid[k]]
    return [choice[k] for k in order]


def closest_solution(X_BT: np.ndarray, q_reference, limits: np.ndarray = JOINT_LIMITS,
                     accept=None) -> np.ndarray | None:
    """The inverse solution within the joint limits nearest `q_reference` (each joint may add 2 pi turns).

    `accept(Q (k, 6)) -> (k,) bool` (e.g. a self-collision check) rules solutions out; the nearest accepted
    one wins.
    """
    return first_accepted(within_limits(inverse(X_BT), q_reference, limits), accept)


def first_accepted(solutions: list[np.ndarray], accept) -> np.ndarray | None:
    """The first of `solutions` that `accept` (all of them checked in one batch; None: accept all) passes."""
    if not len(solutions):
        return None
    if accept is None:
        return solutions[0]
    passed = np.flatnonzero(accept(np.array(solutions)))
    return solutions[passed[0]] if len(passed) else None
