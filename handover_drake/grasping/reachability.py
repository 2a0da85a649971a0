"""Can the arm execute a grasp: closed-form UR5e IK along a straight approach, on one branch, its joint
route from the observation pose clear of the arm itself.

Planning stage 5 of `planner.plan_grasp`. `ReachConfig` is the part of the planner's configuration
these functions read (`PlannerConfig` is one).
"""

from __future__ import annotations

import functools
from typing import Protocol

import numpy as np

from handover_drake.grasping.ur5e_ik import PLANNING_LIMITS, closest_solution, first_accepted, inverse, within_limits
from handover_drake.gripper import GRASP_FRAME_IN_TOOL0_M


class ReachConfig(Protocol):
    X_W_base: np.ndarray            # UR's `base` frame (DH frame 0) in W
    q_reference: np.ndarray         # the observation pose: IK picks the solution nearest it
    pregrasp_m: float               # the pre-grasp, back along the approach
    accept_q: object                # Q (k, 6) -> (k,) bool (the arm model's self-collision check), or None


def X_tool0_G() -> np.ndarray:
    X = np.eye(4)
    X[2, 3] = GRASP_FRAME_IN_TOOL0_M
    return X


@functools.lru_cache(maxsize=16)
def _inverse_of(X_bytes: bytes) -> np.ndarray:
    """np.linalg.inv of a 4 x 4 pose given as its bytes (the base's and the grasp frame's, asked thousands of
    times a plan)."""
    return np.linalg.inv(np.frombuffer(X_bytes).reshape(4, 4))


def _base_tool0(X_WG: np.ndarray, config: ReachConfig) -> np.ndarray:
    """X_base_tool0 for the grasp frame at X_WG."""
    return _inverse_of(np.ascontiguousarray(config.X_W_base, float).tobytes()) @ X_WG \
        @ _inverse_of(X_tool0_G().tobytes())


def reach(X_WG: np.ndarray, config: ReachConfig, q_near: np.ndarray | None = None) -> np.ndarray | None:
    """Joint angles putting the grasp frame at X_WG nearest `q_near` (default the reference), or None
    (out of reach or limits)."""
    X_base_tool0 = _base_tool0(X_WG, config)
    reference = config.q_reference if q_near is None else q_near
    return closest_solution(X_base_tool0, reference, PLANNING_LIMITS, config.accept_q)


def _follow(lines: list, q_start: np.ndarray, accept, max_step_rad: float) -> np.ndarray | None:
    """Down the line's IK solutions from `q_start`, each nearest the last, no jump over `max_step_rad`."""
    q_last = q_start
    for solutions in lines[1:]:
        q = first_accepted(within_limits(solutions, q_last, PLANNING_LIMITS), accept)
        if q is None or np.max(np.abs(q - q_last)) > max_step_rad:
            return None
        q_last = q
    return q_last


def straight_approach(X_WG: np.ndarray, config: ReachConfig, steps: int = 2,
                      max_step_rad: float = 0.6) -> np.ndarray | None:
    """The grasp's joint angles at the end of a straight approach from the pre-grasp on one IK branch:
    each point of the line solved nearest the last one, no joint jumping more than `max_step_rad`
    between points (a jump is a change of branch the arm cannot make on the line); None if not.

    The line starts from the pre-grasp's solution nearest the reference pose; when that branch leaves
    the limits on the way down (an object by the robot's base folds the elbow past its limit), from the
    next nearest, and so on: the wrist turned over may reach it all the way.
    """
    lines = []
    for back in np.linspace(config.pregrasp_m, 0.0, steps + 1):
        X = X_WG.copy()
        X[:3, 3] -= back * X_WG[:3, 2]
        lines.append(inverse(_base_tool0(X, config)))
    accept = config.accept_q
    starts = within_limits(lines[0], config.q_reference, PLANNING_LIMITS)
    passed = np.ones(len(starts), bool) if accept is None or not starts else accept(np.array(starts))
    for q_start in (q for q, ok in zip(starts, passed) if ok):
        if _follow(lines, q_start, accept, max_step_rad) is None:   # the line first (cheap); the route only
            continue                                                  # for a branch that reaches
        if accept is not None:
            q_start = free_route_turn(config.q_reference, q_start, accept)
            if q_start is None:
                continue
        q_end = _follow(lines, q_start, accept, max_step_rad)
        if q_end is not None:
            return q_end
    return None


def free_route_turn(q_from: np.ndarray, q_to: np.ndarray, accept, checks: int = 20,
                    tries: int = 8) -> np.ndarray | None:
    """`q_to` with each joint turned by 0 or 2 pi (within the planning limits) so that the straight
    joint-space route from `q_from` passes `accept` (Q (k, 6) -> (k,) bool) at `checks` points along it: of
    the `tries` nearest turns, the nearest that does; None if none does (or `q_to` itself fails).

    The RMP controller's configuration attractor leads the arm about that route: turning the wrist the
    short way round may fold the gripper into the forearm when the other way is clear (measured: a
    knife by the base, the wrist stuck against the arm for 10 s).
    """
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    if not accept(q_to[None])[0]:
        return None
    other = q_to - np.sign(q_to) * 2 * np.pi
    free = np.abs(other) <= PLANNING_LIMITS + 1e-9
    along = np.linspace(0.0, 1.0, checks)[1:-1, None]
    # The nearest turn first, joint by joint (the squared distance is a sum over joints): most routes are
    # clear, and enumerating every turn costs a plan more than checking them.
    nearest = np.where(free & (np.abs(other - q_from) < np.abs(q_to - q_from)), other, q_to)
    if np.all(accept(q_from + along * (nearest - q_from))):
        return nearest
    joints = np.flatnonzero(free)
    options = []
    for bits in range(2 ** len(joints)):
        q = q_to.copy()
        for k, j in enumerate(joints):
            if bits >> k & 1:
                q[j] = other[j]
        options.append((float(np.sum((q - q_from) ** 2)), bits, q))
    for _, _, q in sorted(options, key=lambda item: item[:2])[:tries]:
        if np.all(accept(q_from + along * (q - q_from))):
            return q
    return None
