"""Task maps from a point on the robot (position p, velocity pdot, Jacobian J, bias Jdot qdot)
to a distance, with its rate, Jacobian and curvature term, for the avoidance leaves."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DistanceMap:
    """d(q) to an obstacle, d_dot, J_d (1 x n) and Jdot_d qdot (1)."""

    d: float
    d_dot: float
    J: np.ndarray
    Jdot_qdot: np.ndarray


def to_plane(p: np.ndarray, pdot: np.ndarray, J: np.ndarray, bias: np.ndarray, normal: np.ndarray,
             offset: float, radius: float = 0.0) -> DistanceMap:
    """Signed distance of a sphere at p above the plane n . x + offset = 0 (n unit)."""
    n = np.asarray(normal, float)
    return DistanceMap(float(n @ p + offset - radius), float(n @ pdot), (n @ J)[None, :], np.array([n @ bias]))


def to_sphere(p: np.ndarray, pdot: np.ndarray, J: np.ndarray, bias: np.ndarray, centre: np.ndarray,
              radius: float) -> DistanceMap:
    """Distance between a sphere of `radius` (robot and obstacle radii summed) and a point p."""
    r = p - np.asarray(centre, float)
    length = max(float(np.linalg.norm(r)), 1e-9)
    u = r / length
    # d/dt u = (I - u u^T) pdot / |r|, so the curvature adds pdot^T (I - u u^T) pdot / |r|.
    curvature = (pdot @ pdot - (u @ pdot) ** 2) / length
    return DistanceMap(length - radius, float(u @ pdot), (u @ J)[None, :], np.array([u @ bias + curvature]))
