"""The handover motion policy: the RMP tree for the UR5e, resolved to joint accelerations.

Leaves (see `leaves.py`):

* goal attractor on the grasp frame's origin (paper, Eq. 5) and an orientation attractor;
* joint-limit avoidance and joint-velocity caps in joint space, and a configuration
  attractor toward the IK solution of the goal (it chooses the route; it also keeps the
  resolve well conditioned near singularities);
* distance avoidance of every control sphere against the table plane, the person's
  spheres (hand, arm, body) and the other objects (a gripper sphere ignores the objects
  next to its own place at the goal: the grasp was checked against the scene cloud).

Spheres on the gripper measure the table from a floor lowered (when needed) to one
influence radius under where the goal puts them, so a grasp near the table is not
pushed away from its own goal (the planner checked that pose against the table). After the
resolve, accelerations are clipped so no joint's next velocity passes its cap.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handover_drake.gripper import PREGRASP_M
from handover_drake.messages import Obstacle
from handover_drake.rmp import kernels
from handover_drake.rmp.core import Rmp, pullback, resolve
from handover_drake.rmp.leaves import (
    DistanceAvoidance,
    GoalAttractor,
    JointLimitAvoidance,
    OrientationAttractor,
    VelocityCap,
    rotation_error,
)
from handover_drake.rmp.taskmaps import to_plane, to_sphere


@dataclass(frozen=True)
class ControlPoints:
    """The robot's collision spheres at one state, stacked (P spheres, n joints)."""

    names: tuple[str, ...]
    p_W: np.ndarray           # (P, 3)
    v_W: np.ndarray           # (P, 3)
    J: np.ndarray             # (P, 3, n) translational Jacobians
    bias: np.ndarray          # (P, 3) Jdot v
    radius_m: np.ndarray      # (P,)
    p_G: np.ndarray           # (P, 3) fixed place in the grasp frame for spheres on the gripper, else nan

    @property
    def on_gripper(self) -> np.ndarray:
        return ~np.isnan(self.p_G[:, 0])


@dataclass(frozen=True)
class ArmSnapshot:
    """What the policy needs of the arm at one state (from `arm_model.ArmModel`)."""

    q: np.ndarray
    v: np.ndarray
    X_WG: np.ndarray          # 4 x 4
    V_WG: np.ndarray          # spatial velocity [w, v] (6)
    J_G: np.ndarray           # 6 x n spatial Jacobian [rotational; translational]
    bias_G: np.ndarray        # Jdot v, [rotational; translational]
    points: ControlPoints


@dataclass(frozen=True)
class PolicyConfig:
    goal: GoalAttractor = GoalAttractor()
    orientation: OrientationAttractor = OrientationAttractor()
    table: DistanceAvoidance = DistanceAvoidance(influence_m=0.04, gain=4.0, length_scale_m=0.015, weight=20.0)
    person: DistanceAvoidance = DistanceAvoidance(influence_m=0.12, gain=8.0, length_scale_m=0.05, weight=30.0)
    objects: DistanceAvoidance = DistanceAvoidance(influence_m=0.05, gain=3.0, length_scale_m=0.02, weight=5.0)
    table_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    table_height_m: float = 0.0
    max_floor_drop_m: float = 0.02      # ... but never more than this under the table (a goal below it stays out)
    goal_neighbour_m: float = 0.03      # objects this close to a gripper sphere's place at the goal are not avoided
                                        # (the last sphere of the arm model is the point between the pads)
    approach_corridor_m: float = PREGRASP_M + 0.02   # ... within this of the goal (the pre-grasp and 2 cm)
    joint_limit_gain: float = 20.0
    max_joint_speed_rad_s: float = 2.0
    max_joint_accel_rad_s2: float = 8.0
    # Joint-space attractor toward the arm configuration that reaches the goal (closed-form IK):
    # it picks the route (which elbow, which way round the wrist); the task-space leaves finish it.
    configuration: GoalAttractor = GoalAttractor(gain=24.0, damping=14.0, softness_m=0.3, weight=1.0)
    # The task-space attractors' metrics fade in as the arm nears that configuration (RMPflow's
    # blending): weight x max(floor, exp(-|q - q_goal|^2 / blend^2)).
    blend_rad: float = 0.4
    posture_weight: float = 1e-3
    blend_floor: float = 0.02
    velocity_horizon_s: float = 0.02    # accelerations are clipped to reach the cap no sooner than this
    # The controller moves its commanded acceleration by at most this per second (`command.limit_jerk`).
    # The safety net below allows for it: an acceleration toward the cap is bounded by sqrt(2 J room),
    # so the jerk-limited command can still unwind it to zero before the speed reaches the cap (a
    # bound on the acceleration alone let a joint overshoot by up to a^2 / 2J = 0.21 rad/s).
    max_joint_jerk_rad_s3: float = 150.0


CLEARANCE_KINDS = ("table", "person", "object")
_UNKNOWN_ERROR = np.full(3, np.nan)         # `kernels.resolve` computes the rotation error itself


def _c(array: np.ndarray) -> np.ndarray:
    """C order (the plant's matrices come in Fortran order): `kernels.resolve` is compiled for one layout."""
    return np.ascontiguousarray(array, dtype=float)


def obstacle_arrays(obstacles: tuple[Obstacle, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(centres (K, 3), radii (K,), which are the person's (K,)) of the obstacle spheres."""
    return (np.array([o.centre_W for o in obstacles], float).reshape(-1, 3),
            np.array([o.radius_m for o in obstacles], float),
            np.array([o.kind == "person" for o in obstacles], bool))


@dataclass
class PolicyOutput:
    qdd: np.ndarray
    clearance_m: dict[str, float] = field(default_factory=dict)   # smallest distance to "table", "person", "object"


def _pull_scalars(J_d: np.ndarray, Jdot_qdot: np.ndarray, f: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, ...]:
    """Sum of the pullbacks of many 1-D RMPs (f_i, a_i) with Jacobian rows J_d (k, n): (M, h)."""
    weighted = J_d * a[:, None]
    return weighted.T @ J_d, weighted.T @ (f - Jdot_qdot)


class HandoverPolicy:
    """Resolve the RMP tree for one arm state, goal pose and obstacle set."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray, config: PolicyConfig = PolicyConfig(),
                 posture_q: np.ndarray | None = None):
        self.config = config
        self.lower, self.upper = np.asarray(lower, float), np.asarray(upper, float)
        self.cap = np.full(len(self.lower), config.max_joint_speed_rad_s)
        self.joint_limits = JointLimitAvoidance(tuple(self.lower), tuple(self.upper), gain=config.joint_limit_gain)
        self.velocity_cap = VelocityCap(tuple(self.cap))
        self.posture_q = None if posture_q is None else np.asarray(posture_q, float)
        self.parameters = kernels.policy_parameters(config, self.joint_limits, self.velocity_cap)
        self._obstacles: tuple = (None, None)

    def __call__(self, arm: ArmSnapshot, X_WD: np.ndarray, obstacles: tuple[Obstacle, ...] = (),
                 q_goal: np.ndarray | None = None, goal_bias: np.ndarray | None = None) -> PolicyOutput:
        """The tree resolved (compiled, `kernels.resolve`; `reference` is the same in numpy). `goal_bias`
        (rotational, translational; 6): an acceleration added to the two attractors, the controller's
        integral action against model error (an unknown payload)."""
        reference, kind = self.route(q_goal, len(arm.q))
        centres, radii, is_person = self.obstacle_arrays(obstacles)
        p = arm.points
        args = (arm.q, arm.v, _c(arm.X_WG), arm.V_WG, _c(arm.J_G), arm.bias_G, _UNKNOWN_ERROR,
                _c(X_WD), reference, kind, np.zeros(6) if goal_bias is None
                else np.asarray(goal_bias, float), p.p_W, p.v_W, p.J, p.bias, p.radius_m, p.p_G, centres, radii,
                is_person, self.lower, self.upper, self.cap, self.parameters)
        qdd, clearance = kernels.resolve(*args)
        if np.isnan(qdd[0]):              # within 1e-3 rad of a half turn: the rotation error's axis from scipy
            qdd, clearance = kernels.resolve(*args[:6], rotation_error(X_WD[:3, :3], arm.X_WG[:3, :3]), *args[7:])
        return PolicyOutput(qdd, dict(zip(CLEARANCE_KINDS, map(float, clearance))))

    def route(self, q_goal: np.ndarray | None, n: int) -> tuple[np.ndarray, int]:
        """`kernels.resolve`'s (q_ref, ref_kind): the goal's IK solution (1), else the rest posture (2), else none (0)."""
        if q_goal is not None:
            return np.asarray(q_goal, float), 1
        return (np.zeros(n), 0) if self.posture_q is None else (self.posture_q, 2)

    def obstacle_arrays(self, obstacles: tuple[Obstacle, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`obstacle_arrays`, kept while the same tuple comes step after step."""
        if obstacles is not self._obstacles[0]:
            self._obstacles = (obstacles, obstacle_arrays(obstacles))
        return self._obstacles[1]

    def reference(self, arm: ArmSnapshot, X_WD: np.ndarray, obstacles: tuple[Obstacle, ...] = (),
                 q_goal: np.ndarray | None = None, goal_bias: np.ndarray | None = None) -> PolicyOutput:
        """`__call__` in numpy: the reference the compiled tree is held to."""
        c = self.config
        n = len(arm.q)
        J_rot, J_pos = arm.J_G[:3], arm.J_G[3:]
        blend = 1.0
        if q_goal is not None:
            blend = max(c.blend_floor, float(np.exp(-np.sum((arm.q - q_goal) ** 2) / c.blend_rad ** 2)))
        goal = c.goal(arm.X_WG[:3, 3], arm.V_WG[3:], X_WD[:3, 3])
        orientation = c.orientation(rotation_error(X_WD[:3, :3], arm.X_WG[:3, :3]), arm.V_WG[:3])
        bias = np.zeros(6) if goal_bias is None else np.asarray(goal_bias, float)
        rmps: list[Rmp] = [
            pullback(Rmp(goal.f + bias[3:], blend * goal.A, name="goal"), J_pos, arm.bias_G[3:]),
            pullback(Rmp(orientation.f + bias[:3], blend * orientation.A, name="orientation"), J_rot,
                     arm.bias_G[:3]),
            self.joint_limits(arm.q, arm.v),         # joint-space leaves need no pullback
            self.velocity_cap(arm.v),
        ]
        if q_goal is not None:
            rmps.append(c.configuration(arm.q, arm.v, q_goal))
        elif self.posture_q is not None:     # no route given: a weak pull to the rest posture, for conditioning
            posture = c.configuration(arm.q, arm.v, self.posture_q)
            rmps.append(Rmp(posture.f, c.posture_weight * np.eye(n), name="posture"))
        M_avoid, h_avoid, clearance = self._avoidance(arm.points, X_WD, obstacles)
        rmps.append(Rmp(None, M_avoid, h_avoid, "avoidance"))
        qdd = resolve(rmps)
        # Safety net: no joint reaches its velocity cap faster than the horizon allows, nor faster
        # than the jerk limit can unwind before it.
        room_up, room_down = np.maximum(self.cap - arm.v, 0.0), np.maximum(self.cap + arm.v, 0.0)
        unwind = 2.0 * c.max_joint_jerk_rad_s3
        high = np.minimum(np.minimum((self.cap - arm.v) / c.velocity_horizon_s, np.sqrt(unwind * room_up)),
                          c.max_joint_accel_rad_s2)
        low = np.maximum(np.maximum((-self.cap - arm.v) / c.velocity_horizon_s, -np.sqrt(unwind * room_down)),
                         -c.max_joint_accel_rad_s2)
        qdd = np.clip(qdd, np.minimum(low, high), np.maximum(low, high))
        return PolicyOutput(qdd, clearance)

    def _avoidance(self, points: ControlPoints, X_WD: np.ndarray,
                   obstacles: tuple[Obstacle, ...]) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
        """All distance leaves (table, person, objects) pulled back and summed, vectorised over the spheres."""
        c = self.config
        n = points.J.shape[2]
        M, h = np.zeros((n, n)), np.zeros(n)
        normal = np.asarray(c.table_normal, float)
        gripper = points.on_gripper
        at_goal = np.where(gripper[:, None], points.p_G @ X_WD[:3, :3].T + X_WD[:3, 3], np.nan)
        # Table: a gripper sphere's floor is lowered to one influence radius under its place at the goal.
        floor = np.full(len(points.names), c.table_height_m)
        if X_WD[:3, 3] @ normal > c.table_height_m:          # a goal under the table gets no lowered floor
            floor[gripper] = np.clip(at_goal[gripper] @ normal - points.radius_m[gripper] - c.table.influence_m,
                                     c.table_height_m - c.max_floor_drop_m, c.table_height_m)
        table = to_plane(points.p_W, points.v_W, points.J, points.bias, normal, -floor, points.radius_m)
        f, a = c.table.batch(table.d, table.d_dot)
        dM, dh = _pull_scalars(table.J, table.Jdot_qdot, f, a)
        M, h = M + dM, h + dh
        robot = points.radius_m > 0            # the point between the pads is the object's, not the robot's
        clearance = {"table": float((points.p_W[robot] @ normal - c.table_height_m - points.radius_m[robot]).min()),
                     "person": np.inf, "object": np.inf}
        if not obstacles:
            return M, h, clearance
        centres = np.array([o.centre_W for o in obstacles], float)
        radii = np.array([o.radius_m for o in obstacles], float)
        is_person = np.array([o.kind == "person" for o in obstacles], bool)
        gaps = np.linalg.norm(points.p_W[:, None, :] - centres[None], axis=2) - radii[None] \
            - points.radius_m[:, None]                                    # (P, K), to pick the pairs
        considered = np.ones_like(gaps, bool)
        # A gripper sphere ignores the objects its goal itself sits next to (the grasp was checked
        # against the scene cloud); it keeps clear of the rest on the way.
        goal_gaps = np.linalg.norm(at_goal[:, None, :] - centres[None], axis=2) - radii[None] \
            - points.radius_m[:, None]
        # ... only within `approach_corridor_m` of the goal (the planner checked the straight approach
        # from the pre-grasp against the scene cloud); farther out, they keep clear.
        arriving = np.linalg.norm(points.p_W[-1] - at_goal[-1]) < c.approach_corridor_m
        near_goal = gripper[:, None] & (goal_gaps < c.goal_neighbour_m) & ~is_person[None] & arriving
        considered &= ~near_goal
        for kind, of_kind in (("person", is_person), ("object", ~is_person)):
            mask = considered & of_kind[None]
            if mask.any():
                clearance[kind] = float(gaps[mask].min())
        for leaf, of_kind in ((c.person, is_person), (c.objects, ~is_person)):
            pairs = np.argwhere(considered & of_kind[None] & (gaps < leaf.influence_m))
            if not len(pairs):
                continue
            p, k = pairs[:, 0], pairs[:, 1]
            m = to_sphere(points.p_W[p], points.v_W[p], points.J[p], points.bias[p], centres[k],
                          radii[k] + points.radius_m[p])
            f, a = leaf.batch(m.d, m.d_dot)
            dM, dh = _pull_scalars(m.J, m.Jdot_qdot, f, a)
            M, h = M + dM, h + dh
        return M, h, clearance
