"""RMP leaves: each maps a task-space state to (f, A).

* `GoalAttractor` (paper, Eq. 5): f = k s(x_g - x) - w xdot with the soft normalisation
  s(v) = v / h(|v|), h(z) = z + c log(1 + exp(-2 c z)) (ARCHITECTURE.md); A = weight I.
  Far from the goal |s| -> 1, so the speed settles near k / w; near it s(v) ~ v / (c log 2).
* `OrientationAttractor`: the same law on the rotation error e = log(R_WD R_WG^T) (axis
  times angle, in W) with the angular velocity (the paper has none; a grasp needs one).
* `JointLimitAvoidance`: per joint, barriers b = exp(-d / l) at the lower and upper
  limit: f = k (b_lo - b_hi) - w (b_lo + b_hi) qdot, A = weight diag(b_lo + b_hi).
* `VelocityCap`: past `onset` of the cap a joint is pulled back to onset x cap:
  f = -k (qdot - onset cap sign qdot), A = weight ((r - onset) / (1 - onset))^2, r = |qdot| / cap.
* `DistanceAvoidance` (1-D, on a distance d from a task map): f = k exp(-d / l) - w min(ddot, 0),
  A = weight (1 - d / r)^2 inside the influence radius r, 0 outside.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handover_drake.rmp.core import Rmp


def soft_normalize(v: np.ndarray, c: float) -> np.ndarray:
    """s(v) = v / h(|v|), h(z) = z + c log(1 + exp(-2 c z))."""
    z = float(np.linalg.norm(v))
    return np.asarray(v, float) / (z + c * np.log1p(np.exp(-2.0 * c * z)))


def rotation_error(R_WD: np.ndarray, R_WG: np.ndarray) -> np.ndarray:
    """Axis times angle (in W) of the rotation taking G's orientation to D's: log(R_WD R_WG^T)."""
    R = R_WD @ R_WG.T
    cos = np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    axis_sin = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if angle < 1e-6:
        return axis_sin
    if np.pi - angle < 1e-3:       # near pi the skew part vanishes: take the axis from the full matrix
        from scipy.spatial.transform import Rotation
        return Rotation.from_matrix(R).as_rotvec()
    return axis_sin * angle / np.sin(angle)


@dataclass(frozen=True)
class GoalAttractor:
    gain: float = 8.0               # kappa, m/s^2
    damping: float = 34.0           # Omega, 1/s
    softness_m: float = 0.04        # c of the soft normalisation
    weight: float = 1.0             # the metric: weight x I (the paper: I)

    def __call__(self, x: np.ndarray, xd: np.ndarray, x_goal: np.ndarray) -> Rmp:
        f = self.gain * soft_normalize(np.asarray(x_goal) - x, self.softness_m) - self.damping * np.asarray(xd)
        return Rmp(f, self.weight * np.eye(len(f)), name="goal")


@dataclass(frozen=True)
class OrientationAttractor:
    gain: float = 12.0              # rad/s^2
    damping: float = 30.0
    softness_rad: float = 0.08
    weight: float = 0.3

    def __call__(self, error: np.ndarray, omega: np.ndarray) -> Rmp:
        f = self.gain * soft_normalize(error, self.softness_rad) - self.damping * np.asarray(omega)
        return Rmp(f, self.weight * np.eye(3), name="orientation")


@dataclass(frozen=True)
class JointLimitAvoidance:
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    gain: float = 20.0
    length_scale_rad: float = 0.1
    damping: float = 20.0
    weight: float = 10.0

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> Rmp:
        b_lo = np.exp(-(q - np.asarray(self.lower)) / self.length_scale_rad)
        b_hi = np.exp(-(np.asarray(self.upper) - q) / self.length_scale_rad)
        f = self.gain * (b_lo - b_hi) - self.damping * (b_lo + b_hi) * qd
        return Rmp(f, np.diag(self.weight * (b_lo + b_hi)), name="joint limits")


@dataclass(frozen=True)
class VelocityCap:
    cap_rad_s: tuple[float, ...]
    onset: float = 0.7
    gain: float = 30.0
    weight: float = 10.0

    def __call__(self, qd: np.ndarray) -> Rmp:
        cap = np.asarray(self.cap_rad_s, float)
        ratio = np.abs(qd) / cap
        active = np.clip((ratio - self.onset) / (1.0 - self.onset), 0.0, None)
        f = -self.gain * (qd - self.onset * cap * np.sign(qd)) * (active > 0)
        return Rmp(f, np.diag(self.weight * active ** 2), name="velocity cap")


@dataclass(frozen=True)
class DistanceAvoidance:
    influence_m: float = 0.08       # no effect beyond this distance
    gain: float = 6.0               # repulsion at contact, m/s^2
    length_scale_m: float = 0.03
    damping: float = 30.0
    weight: float = 20.0

    def __call__(self, d: float, d_dot: float) -> Rmp:
        f, a = self.batch(np.array([d]), np.array([d_dot]))
        return Rmp(f, a[:, None], name="avoidance")

    def batch(self, d: np.ndarray, d_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f, a) for many 1-D distances at once (a = 0 beyond the influence radius)."""
        inside = d < self.influence_m
        f = np.where(inside, self.gain * np.exp(-d / self.length_scale_m) - self.damping * np.minimum(d_dot, 0.0), 0.0)
        a = np.where(inside, self.weight * (1.0 - d / self.influence_m) ** 2, 0.0)
        return f, a
