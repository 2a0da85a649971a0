"""What happens to the resolved acceleration before it is commanded (pure numpy): integral action
near a goal against model error (an unknown payload), and a jerk limit."""

from __future__ import annotations

import numpy as np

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

