"""Ground truth of where a grasp touches an object: its parts' true surfaces in 3D.

Evaluation only. The paper judges a grasp by the part it falls on. Projecting the
grasp's contacts into the label image misjudges contacts the camera cannot see
(a contact on a mug's far wall lands on the rim's pixels in front of it), so the
judge measures in 3D: each placed object's part meshes at its true pose and
scale, and the distance from each contact or pad centre to every part.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from handover_drake.models.catalog import load_catalog
from handover_drake.perception.template_fit import surface_template

ON_OBJECT_M = 0.01       # a contact farther than this from the object's surface touches nothing
PART_FREE_M = 0.01       # a part is left free when no contact or pad centre comes this close


@dataclass(frozen=True)
class PartSurfaces:
    """Surface points of each part of one placed object, in W."""

    trees: dict[str, cKDTree]

    @staticmethod
    def of(placed, catalog=None) -> "PartSurfaces":
        """From a station's placed instance (class, scale, true pose X_WO); `catalog`: the world's (the
        station's; default the shipped one)."""
        template = surface_template((catalog or load_catalog()).get(placed.class_name))
        X = placed.X_WO.GetAsMatrix4() if hasattr(placed.X_WO, "GetAsMatrix4") else np.asarray(placed.X_WO)
        points_W = template.points * placed.scale @ X[:3, :3].T + X[:3, 3]
        return PartSurfaces({part: cKDTree(points_W[template.part_index == k])
                             for k, part in enumerate(template.parts)})

    def distances(self, points_W: np.ndarray) -> dict[str, np.ndarray]:
        """Per part: each point's distance to its surface (m)."""
        return {part: tree.query(np.atleast_2d(points_W))[0] for part, tree in self.trees.items()}

    def touched_parts(self, points_W: np.ndarray) -> list[str | None]:
        """For each point, the part whose surface is nearest, or None when none is within ON_OBJECT_M."""
        d = self.distances(points_W)
        parts = list(d)
        stacked = np.vstack([d[p] for p in parts])
        nearest = np.argmin(stacked, axis=0)
        return [parts[k] if stacked[k, i] <= ON_OBJECT_M else None for i, k in enumerate(nearest)]

    def grasp_on_part(self, contacts_W: np.ndarray, part: str) -> bool:
        """Both finger contacts touch `part` (the robot's part is the one holding the grasp)."""
        return all(p == part for p in self.touched_parts(contacts_W))

    def part_left_free(self, grasp_points_W: np.ndarray, part: str) -> bool:
        """No contact or pad centre comes within PART_FREE_M of `part` (the person's part)."""
        return bool(np.all(self.distances(grasp_points_W)[part] > PART_FREE_M))
