"""CoGrasp scoring of robot grasps against predicted human hands (paper, Eq. 5 and S_a).

* Distance S_d (Eq. 5): the mean squared distance between every gripper point x and
  every hand point y. Expanding ||x - y||^2, the mean over all pairs is
  mean|x|^2 + mean|y|^2 - 2 mean(x) . mean(y), so all grasp-hand pairs cost
  O(G H) after one pass over the points (the paper's quadratic Python loop is what
  made it slow).
* Angle S_a = -(a_g . a_h): approaching from the side opposite the hand scores high.

Each term is averaged over the predicted hands, then normalised over the candidate
grasps (zero mean, unit spread) before the two are added: C = z(S_d) + z(S_a).
Higher is better: far from the hand, from a different direction.
"""

from __future__ import annotations

import functools

import numpy as np

from handover_drake.grasping.antipodal import FINGER_HALF_WIDTH_M, PAD_HALF_DEPTH_M, gripper_boxes


def _box_surface(box, step: float = 0.01) -> np.ndarray:
    axes = [np.linspace(lo, hi, max(2, int(np.ceil((hi - lo) / step)) + 1)) for lo, hi in box]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    lo, hi = np.array([b[0] for b in box]), np.array([b[1] for b in box])
    on_face = np.any(np.isclose(grid, lo) | np.isclose(grid, hi), axis=1)
    return grid[on_face]


@functools.lru_cache(maxsize=1)
def _gripper_surface_parts() -> tuple[np.ndarray, ...]:
    """(positive finger, negative finger, housing...) surface points at zero opening; fingers shift by +-width/2."""
    parts = tuple(_box_surface(box) for box in gripper_boxes(0.0))
    for part in parts:
        part.setflags(write=False)
    return parts


def gripper_points(X_WG: np.ndarray, width_m: float) -> np.ndarray:
    """Points on the surface of the gripper's fingers and palm, in W."""
    positive, negative, *housing = _gripper_surface_parts()
    shift = np.array([width_m / 2, 0.0, 0.0])
    local = np.vstack([positive + shift, negative - shift, *housing])
    return local @ X_WG[:3, :3].T + X_WG[:3, 3]


@functools.lru_cache(maxsize=1)
def _pad_face(step_m: float = 0.006) -> np.ndarray:
    """Points on one pad face at x = 0 in the grasp frame (the fingers shift it by +-width/2)."""
    y = np.linspace(-FINGER_HALF_WIDTH_M, FINGER_HALF_WIDTH_M, 5)
    z = np.arange(-PAD_HALF_DEPTH_M, PAD_HALF_DEPTH_M + 1e-9, step_m)
    yy, zz = np.meshgrid(y, z)
    face = np.column_stack([np.zeros(yy.size), yy.ravel(), zz.ravel()])
    face.setflags(write=False)
    return face


def pad_points(X_WG: np.ndarray, width_m: float) -> np.ndarray:
    """Points on the two pad faces (where the fingers touch the object), in W."""
    face = _pad_face()
    local = np.vstack([face + [width_m / 2, 0.0, 0.0], face - [width_m / 2, 0.0, 0.0]])
    return local @ X_WG[:3, :3].T + X_WG[:3, 3]


# A simple right hand in its frame H: origin at the palm centre, z pointing from the
# palm toward the object (the hand's approach), x along the fingers.
PALM = ((-0.045, 0.045), (-0.04, 0.04), (-0.012, 0.012))
FINGERS = [((0.045, 0.125), (y - 0.008, y + 0.008), (0.0, 0.018)) for y in (-0.03, -0.01, 0.01, 0.03)]
THUMB = ((-0.01, 0.05), (0.04, 0.06), (0.0, 0.035))


@functools.lru_cache(maxsize=1)
def _hand_surface() -> np.ndarray:
    points = np.vstack([_box_surface(box, 0.012) for box in (PALM, *FINGERS, THUMB)])
    points.setflags(write=False)
    return points


def hand_points(X_WH: np.ndarray) -> np.ndarray:
    """Points of the simple hand model (palm, four fingers, thumb), in W."""
    return _hand_surface() @ X_WH[:3, :3].T + X_WH[:3, 3]


def mean_squared_distances(clouds_a: list[np.ndarray], clouds_b: list[np.ndarray]) -> np.ndarray:
    """(A, B) mean over all point pairs of ||x - y||^2 (Eq. 5), vectorised."""
    mean_a = np.array([c.mean(axis=0) for c in clouds_a])
    mean_b = np.array([c.mean(axis=0) for c in clouds_b])
    square_a = np.array([np.mean(np.sum(c * c, axis=1)) for c in clouds_a])
    square_b = np.array([np.mean(np.sum(c * c, axis=1)) for c in clouds_b])
    return square_a[:, None] + square_b[None, :] - 2.0 * mean_a @ mean_b.T


def _standardise(values: np.ndarray) -> np.ndarray:
    spread = values.std()
    return (values - values.mean()) / spread if spread > 1e-12 else np.zeros_like(values)


def cograsp_scores(gripper_clouds: list[np.ndarray], gripper_approaches: np.ndarray,
                   hand_clouds: list[np.ndarray], hand_approaches: np.ndarray) -> dict[str, np.ndarray]:
    """Per grasp: S_d and S_a averaged over the hands, and C = z(S_d) + z(S_a)."""
    s_d = mean_squared_distances(gripper_clouds, hand_clouds).mean(axis=1)
    s_a = -(np.asarray(gripper_approaches) @ np.asarray(hand_approaches).T).mean(axis=1)
    return {"S_d": s_d, "S_a": s_a, "C": _standardise(s_d) + _standardise(s_a)}
