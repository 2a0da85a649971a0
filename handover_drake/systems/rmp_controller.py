"""`RmpController`: the RMP tree resolved at 500 Hz, torques by inverse dynamics.

Reads ``ur5e.state`` and ``X_WG_desired`` (and, when connected, ``obstacles``: a tuple of
`messages.Obstacle`, ``q_desired``: the IK solution of the goal, which picks the
route, and ``gripper.state``: the fingers' opening, where their spheres are), resolves the policy to joint accelerations (jerk-limited), and writes
tau = clip(M qdd + C v - tau_g + J_G^T w, effort limits) on ``ur5e.actuation`` (w: the
payload's support wrench as `PayloadObserver` estimates it). The torque is held
in discrete state between updates (a periodic event), so the controller costs one
policy evaluation per period, not per integrator step. ``clearance`` reports the
smallest distance of the robot's spheres to the table, the person and the objects.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from handover_drake.arm_model import ArmModel
from handover_drake.rmp import controller_step
from handover_drake.rmp.command import GoalIntegrator, PayloadObserver, limit_jerk
from handover_drake.rmp.policy import CLEARANCE_KINDS, HandoverPolicy
from handover_drake.systems.ports import OptionalInputs

_NO_MASS = np.zeros((6, 6))       # the payload observer's mass matrix before its first estimate (unused)


class RmpController(LeafSystem):
    """ur5e.state + X_WG_desired (+ obstacles, q_desired) -> ur5e.actuation, at `period_s`."""

    def __init__(self, arm: ArmModel, policy: HandoverPolicy, period_s: float = 0.002,
                 integrator: GoalIntegrator | None = None,
                 payload: PayloadObserver | None = None):
        super().__init__()
        self._arm, self._policy, self._period = arm, policy, period_s
        self._max_jerk = policy.config.max_joint_jerk_rad_s3     # the policy's safety net allows for it
        self._integrator = integrator or GoalIntegrator()
        self._payload = payload or PayloadObserver()
        self._optional = OptionalInputs()
        i, o = self._integrator, self._payload       # their settings as `controller_step.step` reads them
        self._settings = (np.array([i.gain, i.radius_m, i.angle_rad, i.max_accel]),
                          np.array([o.time_constant_s, o.max_kg, o.max_offset_m, o.gravity]))
        n = len(arm.effort_limits)
        self._state_in = self.DeclareVectorInputPort("ur5e.state", 2 * n)
        self._goal_in = self.DeclareAbstractInputPort("X_WG_desired", AbstractValue.Make(RigidTransform()))
        self._obstacles_in = self.DeclareAbstractInputPort("obstacles", AbstractValue.Make(()))
        self._q_goal_in = self.DeclareVectorInputPort("q_desired", n)
        self._gripper_in = self.DeclareVectorInputPort("gripper.state", 2)
        self._torque = self.DeclareDiscreteState(n)
        self._clearance = self.DeclareDiscreteState(np.full(len(CLEARANCE_KINDS), 10.0))
        self._integral = self.DeclareDiscreteState(np.zeros(12))
        self._qdd = self.DeclareDiscreteState(n)         # the last commanded acceleration (jerk limit)
        self._observer = self.DeclareDiscreteState(np.full(n + 3, np.nan))   # last velocity, payload
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        self.DeclareStateOutputPort("ur5e.actuation", self._torque)
        self.DeclareStateOutputPort("clearance", self._clearance)

    @property
    def policy(self) -> HandoverPolicy:
        return self._policy

    def torques(self, x: np.ndarray, X_WD: np.ndarray, obstacles=(), q_goal=None,
                integral: np.ndarray | None = None, last_qdd: np.ndarray | None = None,
                observer: np.ndarray | None = None, opening_m: float | None = None):
        """The pure step: state, goal, integral, last acceleration and observer state (last velocity,
        payload state), the fingers' opening (None: fully open) in; (clipped torques, clearances, new
        integral, commanded acceleration, new observer state) out."""
        n = len(self._arm.effort_limits)
        q, v = x[:n], x[n:]
        snapshot = self._arm.snapshot(q, v, opening_m)
        integral = np.zeros(12) if integral is None else integral
        payload = self._payload.initial_state()
        if observer is not None and last_qdd is not None and np.all(np.isfinite(observer)):
            payload = self._payload.step(observer[n:], self._arm.mass_matrix(q), snapshot.J_G, last_qdd,
                                         (v - observer[:n]) / self._period, self._period)
        out = self._policy(snapshot, X_WD, tuple(obstacles), q_goal, self._integrator.bias(integral))
        qdd = out.qdd if last_qdd is None else limit_jerk(out.qdd, last_qdd, self._max_jerk, self._period)
        tau = self._arm.inverse_dynamics(q, v, qdd) + snapshot.J_G.T @ self._payload.support_wrench_W(payload)
        limits = self._arm.effort_limits
        integral = self._integrator.step(integral, snapshot.X_WG, X_WD, self._period)
        return (np.clip(tau, -limits, limits), out.clearance_m, integral, qdd,
                np.concatenate([v, payload]))

    def step(self, x: np.ndarray, X_WD: np.ndarray, obstacles=(), q_goal=None, integral=None, last_qdd=None,
             observer=None, opening_m: float | None = None):
        """`torques` in one compiled call (`rmp.controller_step.step`) where it can (`last_qdd` given, the
        rotation error not within 1e-3 rad of a half turn), else `torques`; the same five results."""
        n = len(self._arm.effort_limits)
        if last_qdd is None:
            return self.torques(x, X_WD, obstacles, q_goal, integral, last_qdd, observer, opening_m)
        q, v = np.ascontiguousarray(x[:n], dtype=float), np.ascontiguousarray(x[n:], dtype=float)
        # The observer, integral and last qdd as writable copies: the Diagram's discrete state reads are read-only
        # views, and numba compiles (and loads from its cache, 0.5 s) another `step` for read-only arrays than
        # `controller_step.warm_up`'s.
        observer = np.full(n + 3, np.nan) if observer is None else np.array(observer, float)
        M = np.ascontiguousarray(self._arm.mass_matrix(q)) if np.all(np.isfinite(observer)) else _NO_MASS
        policy = self._policy
        reference, kind = policy.route(q_goal, n)
        qdd, clearance, integral_new, estimate, support, ok = controller_step.step(
            q, v, np.ascontiguousarray(X_WD, dtype=float), *policy.obstacle_arrays(tuple(obstacles)), reference, kind,
            np.zeros(12) if integral is None else np.array(integral, float), np.array(last_qdd, float), observer,
            M, np.nan if opening_m is None else float(opening_m), *self._arm.chain(), *self._arm.fingers(),
            self._arm.radii, policy.lower, policy.upper, policy.cap, policy.parameters,
            self._settings[0], self._settings[1], self._period, self._max_jerk)
        if not ok:
            return self.torques(x, X_WD, obstacles, q_goal, integral, last_qdd, observer, opening_m)
        tau = self._arm.inverse_dynamics(q, v, qdd) + support
        limits = self._arm.effort_limits
        return (np.clip(tau, -limits, limits), dict(zip(CLEARANCE_KINDS, map(float, clearance))), integral_new, qdd,
                np.concatenate([v, estimate]))

    def _update(self, context, discrete_state) -> None:
        obstacles = self._optional.eval(self._obstacles_in, context, ())
        q_goal = self._optional.eval(self._q_goal_in, context, None)
        gripper = self._optional.eval(self._gripper_in, context, None)
        tau, clearance, integral, qdd, observer = self.step(
            self._state_in.Eval(context), self._goal_in.Eval(context).GetAsMatrix4(), obstacles, q_goal,
            context.get_discrete_state(self._integral).get_value(), context.get_discrete_state(self._qdd).get_value(),
            context.get_discrete_state(self._observer).get_value(), None if gripper is None else float(gripper[0]))
        discrete_state.get_mutable_vector(self._observer).SetFromVector(observer)
        discrete_state.get_mutable_vector(self._integral).SetFromVector(integral)
        discrete_state.get_mutable_vector(self._qdd).SetFromVector(qdd)
        discrete_state.get_mutable_vector(self._torque).SetFromVector(tau)
        discrete_state.get_mutable_vector(self._clearance).SetFromVector(
            [min(clearance[k], 10.0) for k in CLEARANCE_KINDS])



