"""How hard to squeeze: the gripper's full force, but gently on a thin edge.

A 3 mm knife blade lying on the table meets the 36 mm pads on a 2-3 mm strip at
their lower edge. Squeezed with the gripper's full 60 N the soft pads sink into
that strip and the blade pops out as it is lifted (measured: the blade slipped
in 5 of 7 knife requests; one of them held at 15 N, slipped at 30 N and 45 N).
Anything thicker needs the full force: scissors (8 mm) squeezed with 40 N turn
out of the pads under their own weight (Table 6: 6 / 6 at 60 N, 4 / 6 at 40 N),
and held by their tips with the pads over only 2 mm of them, 11 N drops them
while 60 N holds. So a plate thinner than `THIN_PLATE_M` lying on the table,
taken from above, is squeezed with a bounded pressure over the contact patch (at
least `MIN_GRIP_FORCE_N`); anything else with the gripper's limit. Both come from
the object's (completed) cloud between the pads: the plate's thickness is how
high above the table it reaches there, the patch is its extent along the approach
inside the pads' depth (the table the far side) times its extent along the pads'
width.
"""

from __future__ import annotations

import numpy as np

from handover_drake.grasping.antipodal import FINGER_HALF_WIDTH_M, PAD_HALF_DEPTH_M, cross3
from handover_drake.perception.segmentation import TablePlane

THIN_PLATE_M = 0.005             # an object between the pads no higher than this above the table
MAX_PAD_PRESSURE_PA = 2.7e5      # on such a plate: 14 N on a 2.4 mm x 22 mm strip
MIN_GRIP_FORCE_N = 8.0           # never less: a light object still needs some squeeze
GRAVITY_DIRECTION_W = np.array([0.0, 0.0, -1.0])


def _between_pads(X_WG: np.ndarray, width_m: float, points_W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the points between the pad faces (plus 2 mm), within the pads' width and near their depth; them
    in the grasp frame)."""
    points_W = np.asarray(points_W, float).reshape(-1, 3)
    local = (points_W - X_WG[:3, 3]) @ X_WG[:3, :3]
    inside = ((np.abs(local[:, 0]) <= width_m / 2 + 0.002) & (np.abs(local[:, 1]) <= FINGER_HALF_WIDTH_M)
              & (np.abs(local[:, 2]) <= PAD_HALF_DEPTH_M + 0.01))
    return points_W[inside], local[inside]


def _from_above(X_WG: np.ndarray, table: TablePlane) -> float | None:
    """How steeply the approach points down at the table (-approach . normal), or None if not from above."""
    toward = -float(X_WG[:3, 2] @ table.normal)
    return toward if toward > 0.5 else None


def plate_thickness(X_WG: np.ndarray, width_m: float, points_W: np.ndarray, table: TablePlane) -> float | None:
    """How high above the table the object between the pads reaches, m; None unless taken from above."""
    if _from_above(X_WG, table) is None:
        return None
    inside, _ = _between_pads(X_WG, width_m, points_W)
    return float(np.max(table.height(inside))) if len(inside) else 0.0


def contact_patch(X_WG: np.ndarray, width_m: float, points_W: np.ndarray,
                  table: TablePlane | None = None) -> tuple[float, float]:
    """(height along the approach, length along the pads' width) of the object between the pads, m.

    Points between the pad faces (plus 2 mm) and within the pads' width; their span along the
    approach clipped to the pads' depth. `table`: an object resting on the table reaches down
    to it, seen or not.
    """
    _, local = _between_pads(X_WG, width_m, points_W)
    if not len(local):
        return 0.0, 0.0
    z, y = local[:, 2], local[:, 1]
    near, far = float(z.min()), float(z.max())
    down = None if table is None else _from_above(X_WG, table)
    if down is not None:                       # from above: the table lies ahead of the pads
        far = max(far, float(table.height(X_WG[:3, 3])) / down)
    height = min(far, PAD_HALF_DEPTH_M) - max(near, -PAD_HALF_DEPTH_M)
    length = float(y.max() - y.min())
    return float(np.clip(height, 0.0, 2 * PAD_HALF_DEPTH_M)), float(np.clip(length, 0.0, 2 * FINGER_HALF_WIDTH_M))


def grip_force(X_WG: np.ndarray, width_m: float, points_W: np.ndarray, table: TablePlane | None,
               max_pressure_pa: float = MAX_PAD_PRESSURE_PA, min_force_n: float = MIN_GRIP_FORCE_N,
               thin_plate_m: float = THIN_PLATE_M) -> float | None:
    """The squeeze of each pad, N, on a thin plate lying on the table: `max_pressure_pa` over the contact
    patch, at least `min_force_n`. None (the gripper's own limit) for anything else.
    """
    thickness = None if table is None else plate_thickness(X_WG, width_m, points_W, table)
    if thickness is None or thickness >= thin_plate_m:
        return None
    height, length = contact_patch(X_WG, width_m, points_W, table)
    # The cloud's spacing (a few mm) makes a lone row of points look like no length at all.
    length = max(length, 0.5 * 2 * FINGER_HALF_WIDTH_M)
    return float(max(min_force_n, max_pressure_pa * height * length))


def hull_weight_n(points_W: np.ndarray, density_kg_m3: float, gravity_m_s2: float = 9.81) -> float:
    """An object's weight guessed from its (completed) cloud: the convex hull's volume x `density_kg_m3`
    (0 for a flat or degenerate cloud)."""
    from scipy.spatial import ConvexHull, QhullError
    try:
        volume = ConvexHull(np.asarray(points_W, float).reshape(-1, 3)).volume
    except QhullError:
        volume = 0.0
    return float(density_kg_m3 * volume * gravity_m_s2)


def torsion_radius(height_m: float, length_m: float, samples: int = 7) -> float:
    """Mean distance of a `height_m` x `length_m` patch's points from its centre, m: the lever of
    its friction against a twist about the patch's normal (uniform pressure)."""
    a = (np.arange(samples) + 0.5) / samples - 0.5
    u, v = np.meshgrid(a * height_m, a * length_m)
    return float(np.mean(np.hypot(u, v)))


def twist_ratio(X_WG: np.ndarray, width_m: float, points_W: np.ndarray, table: TablePlane | None,
                weight_n: float, force_n: float, friction: float,
                gravity_W: np.ndarray = GRAVITY_DIRECTION_W) -> float:
    """Gravity's twist about the closing axis (the object's weight at its cloud's centroid) over what
    the two pads' friction resists with `force_n` each: above 1 the object turns out of the pads."""
    points_W = np.asarray(points_W, float).reshape(-1, 3)
    lever = float(X_WG[:3, 0] @ cross3(points_W.mean(axis=0) - X_WG[:3, 3], gravity_W))
    height, length = contact_patch(X_WG, width_m, points_W, table)
    radius = torsion_radius(height, max(length, 0.005))
    return abs(lever) * weight_n / max(2.0 * friction * force_n * radius, 1e-9)
