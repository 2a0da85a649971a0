"""Joint-space PD with gravity compensation, torques clipped to the effort limits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointPdGains:
    """Per-joint gains and limits of the holding controller."""

    kp: np.ndarray            # N m / rad
    kd: np.ndarray            # N m s / rad
    effort_limit: np.ndarray  # N m


def pd_gravity_torque(q: np.ndarray, v: np.ndarray, q_desired: np.ndarray,
                      gravity_torque: np.ndarray, gains: JointPdGains) -> np.ndarray:
    """tau = kp (q_d - q) - kd v - tau_g(q), clipped to +-effort_limit.

    ``gravity_torque`` is the generalized force gravity applies (Drake's
    CalcGravityGeneralizedForces), so compensating it means subtracting it.
    """
    tau = gains.kp * (q_desired - q) - gains.kd * v - gravity_torque
    return np.clip(tau, -gains.effort_limit, gains.effort_limit)
