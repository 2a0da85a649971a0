"""Task maps from points on the robot (positions p, velocities pdot, Jacobians J, bias Jdot qdot) to
distances, with their rates, Jacobians and curvature terms, for the avoidance leaves.

Stacked: k points at once (p (k, 3), J (k, 3, n)); one point (p (3,), J (3, n)) is a stack of one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DistanceMap:
    """Distances d(q) (k,), d_dot (k,), J_d (k, n) and Jdot_d qdot (k,)."""

    d: np.ndarray
    d_dot: np.ndarray
    J: np.ndarray
    Jdot_qdot: np.ndarray


def _stacked(p, pdot, J, bias):
    J = np.asarray(J, float)
    return (np.atleast_2d(p), np.atleast_2d(pdot), J[None] if J.ndim == 2 else J, np.atleast_2d(bias))


def to_plane(p: np.ndarray, pdot: np.ndarray, J: np.ndarray, bias: np.ndarray, normal: np.ndarray,
             offset, radius=0.0) -> DistanceMap:
    """Signed distances of spheres (radii `radius`) at p above the plane n . x + offset = 0 (n unit)."""
    p, pdot, J, bias = _stacked(p, pdot, J, bias)
    n = np.asarray(normal, float)
    return DistanceMap(p @ n + offset - radius, pdot @ n, np.einsum("i,kin->kn", n, J), bias @ n)


def to_sphere(p: np.ndarray, pdot: np.ndarray, J: np.ndarray, bias: np.ndarray, centre: np.ndarray,
              radius) -> DistanceMap:
    """Distances between points p and spheres at `centre` whose radius (robot and obstacle radii summed) is given."""
    p, pdot, J, bias = _stacked(p, pdot, J, bias)
    r = p - np.atleast_2d(np.asarray(centre, float))
    length = np.maximum(np.linalg.norm(r, axis=1), 1e-9)
    u = r / length[:, None]
    d_dot = np.einsum("ki,ki->k", u, pdot)
    # d/dt u = (I - u u^T) pdot / |r|, so the curvature adds pdot^T (I - u u^T) pdot / |r|.
    curvature = (np.einsum("ki,ki->k", pdot, pdot) - d_dot ** 2) / length
    return DistanceMap(length - radius, d_dot, np.einsum("ki,kin->kn", u, J),
                       np.einsum("ki,ki->k", u, bias) + curvature)
