"""What happens to the resolved acceleration before it is commanded (pure functions of their state):
integral action near a goal against model error, an observer of the payload's weight, and a jerk limit.
The two 500 Hz steps are compiled (`kernels`), their numpy forms kept as `step_reference`."""

from __future__ import annotations

import numpy as np

from handover_drake.rmp import kernels
from handover_drake.rmp.leaves import rotation_error


def limit_jerk(qdd: np.ndarray, last_qdd: np.ndarray, max_jerk: float, dt: float) -> np.ndarray:
    """The acceleration moved from `last_qdd` toward `qdd` by at most max_jerk dt per joint."""
    step = max_jerk * dt
    return last_qdd + np.clip(qdd - last_qdd, -step, step)


class GoalIntegrator:
    """Integral action on the grasp frame's pose error near a goal (pure; state is a 12-vector).

    state = [integral of (rotation error, position error) (6), goal position (3), unused (3)].
    It integrates only within `radius_m` / `angle_rad` of the goal, resets when the goal moves or
    the frame is pushed twice that far off, and its acceleration k_i * integral is clipped to
    `max_accel`.
    """

    def __init__(self, gain: float = 300.0, radius_m: float = 0.06, angle_rad: float = 0.3,
                 max_accel: float = 8.0):
        self.gain, self.radius_m, self.angle_rad, self.max_accel = gain, radius_m, angle_rad, max_accel

    def bias(self, state: np.ndarray) -> np.ndarray:
        return np.clip(self.gain * state[:6], -self.max_accel, self.max_accel)

    def step(self, state: np.ndarray, X_WG: np.ndarray, X_WD: np.ndarray, dt: float) -> np.ndarray:
        """Compiled (`kernels.integrator_step`, 500 Hz); `step_reference` is the same in numpy."""
        new = kernels.integrator_step(np.ascontiguousarray(state, dtype=float), np.ascontiguousarray(X_WG, dtype=float),
                                      np.ascontiguousarray(X_WD, dtype=float), float(dt), self.gain, self.radius_m,
                                      self.angle_rad, self.max_accel)
        return self.step_reference(state, X_WG, X_WD, dt) if np.isnan(new[0]) else new

    def step_reference(self, state: np.ndarray, X_WG: np.ndarray, X_WD: np.ndarray, dt: float) -> np.ndarray:
        new = state.copy()
        if np.linalg.norm(X_WD[:3, 3] - state[6:9]) > 1e-6:
            new[:6] = 0.0
            new[6:9] = X_WD[:3, 3]
        e_p = X_WD[:3, 3] - X_WG[:3, 3]
        e_r = rotation_error(X_WD[:3, :3], X_WG[:3, :3])
        if np.linalg.norm(e_p) < self.radius_m and np.linalg.norm(e_r) < self.angle_rad:
            limit = self.max_accel / self.gain
            new[:6] = np.clip(new[:6] + np.concatenate([e_r, e_p]) * dt, -limit, limit)
        elif np.linalg.norm(e_p) > 2 * self.radius_m or np.linalg.norm(e_r) > 2 * self.angle_rad:
            new[:6] = 0.0            # pushed far off (a detour, a collision): no stale integral to wind up
        return new




class PayloadObserver:
    """The payload's weight and its moment at the grasp frame, from how far the arm falls short of
    its commanded acceleration (pure; state is [m kg, support torque about W's x and y (N m)]).

    Inverse dynamics on the arm model commands tau = M qdd_cmd + C v - tau_g + J_G^T w (w: the
    estimated support wrench [torque; force] at the grasp frame, in W). An unmodelled load makes
    the arm accelerate at qdd with M (qdd_cmd - qdd) = J_G^T r, r the support still missing; a
    first-order filter (`time_constant_s`) adds r's weight-like part to the estimate: the vertical
    force (m in [0, `max_kg`]) and the horizontal torque an off-centre weight makes (at most
    m g `max_offset_m`). Contact from below (the table) only lowers m, to zero; the person taking
    the object's weight brings it back to zero. A held drill's 0.9 kg sagged the wrist by
    centimetres: through the wrist's small inertia the task-space integral cannot balance it.
    """

    def __init__(self, time_constant_s: float = 0.15, max_kg: float = 1.5, max_offset_m: float = 0.15,
                 gravity: float = 9.81):
        self.time_constant_s, self.max_kg, self.max_offset_m = time_constant_s, max_kg, max_offset_m
        self.gravity = gravity

    def initial_state(self) -> np.ndarray:
        return np.zeros(3)

    def support_wrench_W(self, state: np.ndarray) -> np.ndarray:
        """[torque; force] (6) the arm adds at the grasp frame to carry the estimated payload."""
        return np.array([state[1], state[2], 0.0, 0.0, 0.0, state[0] * self.gravity])

    def step(self, state: np.ndarray, M: np.ndarray, J_G: np.ndarray, qdd_commanded: np.ndarray,
             qdd_measured: np.ndarray, dt: float) -> np.ndarray:
        """Compiled (`kernels.payload_step`, 500 Hz); `step_reference` is the same in numpy."""
        def c(a):
            return np.ascontiguousarray(a, dtype=float)
        return kernels.payload_step(c(state), c(M), c(J_G), c(qdd_commanded), c(qdd_measured), float(dt),
                                    self.time_constant_s, self.max_kg, self.max_offset_m, self.gravity)

    def step_reference(self, state: np.ndarray, M: np.ndarray, J_G: np.ndarray, qdd_commanded: np.ndarray,
                       qdd_measured: np.ndarray, dt: float) -> np.ndarray:
        residual = M @ (np.asarray(qdd_commanded) - np.asarray(qdd_measured))       # = J_G^T r
        r = np.linalg.lstsq(J_G.T, residual, rcond=None)[0]
        alpha = min(dt / self.time_constant_s, 1.0)
        mass = float(np.clip(state[0] + alpha * r[5] / self.gravity, 0.0, self.max_kg))
        limit = mass * self.gravity * self.max_offset_m
        torque = np.clip(state[1:3] + alpha * r[:2], -limit, limit)
        return np.array([mass, torque[0], torque[1]])
