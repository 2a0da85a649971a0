"""How well a parallel-jaw grasp resists its load: the pads' patches against the object's weight.

A planning stage of its own (`planner.rank` uses it in every setting). Each pad presses the object
with the grip force F over a contact patch: its height `h` along the approach (within the pads' 36 mm
depth) and its length `L` along the pads' 22 mm width, read off the object's completed cloud: its
points within `CONTACT_BAND_M` of the pad's face once closed (`pad_patches`). The load is the object's weight at its estimated centre of mass
(the cloud's centroid; the weight from its convex hull, `grip_force.hull_weight_n`), times
(1 + a / g) for the lift's upward acceleration a. At the grasp frame G (x closing, y along the pads'
width, z along the approach) it is a force f and a moment tau = (c - p_G) x f. What the two pads resist:

* sliding and twisting (soft-finger contacts, the elliptic limit surface of each patch): the force
  across the closing axis, |f_yz| <= 2 mu F, and the twist about it, |tau_x| <= mu F (r1 + r2), with r a
  patch's mean distance from its centre (`grip_force.torsion_radius`); combined
  sqrt((|f_yz| / 2 mu F)^2 + (tau_x / mu F (r1 + r2))^2) <= 1 (Howe and Cutkosky, "Practical force-motion
  models for sliding manipulation", IJRR 1996, the ellipse approximation);
* tilting about the two axes across the closing axis: the pressure's centre moves within the patches,
  so |tau_y| <= F h and |tau_z| <= F L (the two pads push in opposite directions from opposite ends).

`utilisation` is the largest of these ratios: above 1 the object slides, turns or tilts out of the
pads. `engagement` is how much of the pads' depth the object fills (h over 36 mm): a 3 mm blade
pinched at the pads' lower edge, where a compliant pad's pressure falls to nothing, holds less than
the same load in the pads' middle: the part of the patch within `EDGE_BAND_M` (the pad's half
thickness, where the pressure field of a 6 mm compliant pad is bounded by the distance to its tip
face and its gradient turns toward the tip) counts half, in the engagement and in the tilt's lever.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handover_drake.grasping.antipodal import FINGER_HALF_WIDTH_M, PAD_HALF_DEPTH_M, WIDTH_MARGIN_M, cross3
from handover_drake.grasping.grip_force import GRAVITY_DIRECTION_W, torsion_radius
from handover_drake.perception.segmentation import TablePlane

G_M_S2 = 9.81
LIFT_ACCEL_M_S2 = 2.0     # the lift's upward acceleration the grasp is sized for. Measured (gripper, 50 ms mean)
                          # on three Table 6 tuning lifts: peak 2.2 (cup), 1.8 (banana), 1.4 m/s2 (the 0.9 kg drill);
                          # braking at the top 0.6-0.7
CONTACT_BAND_M = WIDTH_MARGIN_M / 2 + 0.002   # how far inside a pad's face, once closed, the object touches it
EDGE_BAND_M = 0.003       # the pads' half thickness: within it of their tip face the pressure falls away


@dataclass(frozen=True)
class LoadCheck:
    """What share of what the pads resist the load needs (<= 1 holds), and how deep the object sits."""

    utilisation: float          # the largest of the three below
    slide_twist: float          # across the closing axis and about it (the limit surface)
    tilt: float                 # about the two axes across the closing axis
    engagement: float           # the patch's height over the pads' depth, 0..1
    patch_m: tuple[float, float]  # (height along the approach, length along the pads' width)


def pad_patches(X_WG: np.ndarray, width_m: float, points_W: np.ndarray) -> np.ndarray:
    """Each pad's contact patch on the cloud, (2, 4): (near, far) along the approach and (low, high) along
    the pads' width, in the grasp frame, m; NaN where a pad touches nothing. The patch is the object's
    points within `CONTACT_BAND_M` of the pad's face once closed (the grasp's width keeps 2 mm a side;
    the pads sink about 2 mm into what they squeeze) and inside the pad's face."""
    local = (np.asarray(points_W, float).reshape(-1, 3) - X_WG[:3, 3]) @ X_WG[:3, :3]
    on_face = (np.abs(local[:, 1]) <= FINGER_HALF_WIDTH_M) & (np.abs(local[:, 2]) <= PAD_HALF_DEPTH_M)
    patches = np.full((2, 4), np.nan)
    for k, sign in enumerate((1.0, -1.0)):
        touching = local[on_face & (sign * local[:, 0] >= width_m / 2 - CONTACT_BAND_M)]
        if len(touching):
            patches[k] = (touching[:, 2].min(), touching[:, 2].max(), touching[:, 1].min(), touching[:, 1].max())
    return patches


def load_check(X_WG: np.ndarray, width_m: float, points_W: np.ndarray, table: TablePlane | None,
               weight_n: float, force_n: float, friction: float, com_W: np.ndarray | None = None,
               lift_accel_m_s2: float = LIFT_ACCEL_M_S2, gravity_W: np.ndarray = GRAVITY_DIRECTION_W) -> LoadCheck:
    """The load check of one grasp on the object's (completed) cloud; `com_W` defaults to its centroid.
    `table`: an object resting on it, taken from above, reaches down to it between the pads, seen or not."""
    points_W = np.asarray(points_W, float).reshape(-1, 3)
    com = points_W.mean(axis=0) if com_W is None else np.asarray(com_W, float)
    patches = pad_patches(X_WG, width_m, points_W)
    if np.isnan(patches).any():                     # a pad on nothing: no hold at all
        return LoadCheck(np.inf, np.inf, np.inf, 0.0, (0.0, 0.0))
    if table is not None and -float(X_WG[:3, 2] @ table.normal) > 0.5:
        reach_m = float(table.height(X_WG[:3, 3])) / -float(X_WG[:3, 2] @ table.normal)
        patches[:, 1] = np.maximum(patches[:, 1], min(reach_m, PAD_HALF_DEPTH_M) - 0.001)
    heights = patches[:, 1] - patches[:, 0]
    lengths = np.maximum(patches[:, 3] - patches[:, 2], 0.005)   # a row of points still has some length
    in_band = np.maximum(0.0, patches[:, 1] - np.maximum(patches[:, 0], PAD_HALF_DEPTH_M - EDGE_BAND_M))
    levers = np.maximum(heights - 0.5 * in_band, 0.001)
    R = X_WG[:3, :3]
    f_W = weight_n * (1.0 + lift_accel_m_s2 / G_M_S2) * np.asarray(gravity_W, float)
    f_G = R.T @ f_W
    tau_G = R.T @ cross3(com - X_WG[:3, 3], f_W)
    force_n = max(force_n, 1e-9)
    radius = sum(torsion_radius(h, l) for h, l in zip(np.maximum(heights, 0.001), lengths))
    slide = float(np.hypot(np.hypot(f_G[1], f_G[2]) / (2 * friction * force_n),
                           tau_G[0] / (friction * force_n * radius)))
    tilt = float(max(abs(tau_G[1]) / (force_n * levers.mean()), abs(tau_G[2]) / (force_n * lengths.mean())))
    engagement = float(np.clip(levers.min() / (2 * PAD_HALF_DEPTH_M), 0.0, 1.0))
    return LoadCheck(max(slide, tilt), slide, tilt, engagement, (float(heights.min()), float(lengths.min())))
