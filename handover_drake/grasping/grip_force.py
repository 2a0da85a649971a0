"""How hard to squeeze: the gripper's full force, but gently on a thin edge.

A 3 mm knife blade lying on the table meets the 36 mm pads on a 2-3 mm strip at
their lower edge. Squeezed with the gripper's full 60 N the soft pads sink into
that strip and the blade pops out as it is lifted (measured: the blade slipped
in 5 of 7 knife requests; one of them held at 15 N, slipped at 30 N and 45 N).
A thicker contact needs the full force: scissors (7 mm) squeezed with 40 N turn
out of the pads under their own weight (Table 6: 6 / 6 at 60 N, 4 / 6 at 40 N).
So a contact patch thinner than `THIN_EDGE_M` is squeezed with a bounded
pressure over its area (at least `MIN_GRIP_FORCE_N`), anything else with the
gripper's limit. The patch is estimated from the object's (completed) cloud: its
extent along the approach inside the pads' depth (the table counts as the far
side of an object resting on it) times its extent along the pads' width.
"""

from __future__ import annotations

import numpy as np

from handover_drake.grasping.antipodal import FINGER_HALF_WIDTH_M, PAD_HALF_DEPTH_M
from handover_drake.perception.segmentation import TablePlane

THIN_EDGE_M = 0.004              # a contact patch thinner than this (along the approach) is an edge
MAX_PAD_PRESSURE_PA = 2.7e5      # on an edge: 14 N on a 2.4 mm x 22 mm strip
MIN_GRIP_FORCE_N = 8.0           # never less: a light object still needs some squeeze


def contact_patch(X_WG: np.ndarray, width_m: float, points_W: np.ndarray,
                  table: TablePlane | None = None) -> tuple[float, float]:
    """(height along the approach, length along the pads' width) of the object between the pads, m.

    Points between the pad faces (plus 2 mm) and within the pads' width; their span along the
    approach clipped to the pads' depth. `table`: an object resting on the table reaches down
    to it, seen or not.
    """
    local = (np.asarray(points_W, float).reshape(-1, 3) - X_WG[:3, 3]) @ X_WG[:3, :3]
    inside = ((np.abs(local[:, 0]) <= width_m / 2 + 0.002) & (np.abs(local[:, 1]) <= FINGER_HALF_WIDTH_M)
              & (np.abs(local[:, 2]) <= PAD_HALF_DEPTH_M + 0.01))
    if not inside.any():
        return 0.0, 0.0
    z, y = local[inside, 2], local[inside, 1]
    near, far = float(z.min()), float(z.max())
    if table is not None:
        toward = float(X_WG[:3, 2] @ table.normal)
        if toward < -0.5:                      # from above: the table lies ahead of the pads
            far = max(far, float(table.height(X_WG[:3, 3])) / -toward)
    height = min(far, PAD_HALF_DEPTH_M) - max(near, -PAD_HALF_DEPTH_M)
    length = float(y.max() - y.min())
    return float(np.clip(height, 0.0, 2 * PAD_HALF_DEPTH_M)), float(np.clip(length, 0.0, 2 * FINGER_HALF_WIDTH_M))


def grip_force(X_WG: np.ndarray, width_m: float, points_W: np.ndarray, table: TablePlane | None = None,
               max_pressure_pa: float = MAX_PAD_PRESSURE_PA, min_force_n: float = MIN_GRIP_FORCE_N,
               thin_edge_m: float = THIN_EDGE_M) -> float | None:
    """The squeeze of each pad, N, on a thin edge: `max_pressure_pa` over the contact patch, at least
    `min_force_n`. None (the gripper's own limit) for any thicker contact.
    """
    height, length = contact_patch(X_WG, width_m, points_W, table)
    if height >= thin_edge_m:
        return None
    # The cloud's spacing (a few mm) makes a lone row of points look like no length at all.
    length = max(length, 0.5 * 2 * FINGER_HALF_WIDTH_M)
    return float(max(min_force_n, max_pressure_pa * height * length))
