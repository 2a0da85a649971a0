"""The selected object's class template, fitted to its points: completion and part labels in 3D.

When the detector names a catalog class and its surface template fits the
object's points closely (`perception/template_fit.py`), the template at the
fitted pose is a shape prior: it fills in the surfaces the camera cannot see
(a drill's handle under its barrel, the far wall of a bowl) where extrusion to
the table would invent solid walls, and it labels every point of the completed
cloud with its part in 3D (a mug's rim and its body share an outline from above).
Otherwise the planner falls back to extrusion and the image masks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from handover_drake.grasping.cloud import ObjectCloud
from handover_drake.models.catalog import load_catalog
from handover_drake.perception.segmentation import Instance, TablePlane, mask_box
from handover_drake.perception.template_fit import MAX_FIT_ERROR_M, dense_surface

if TYPE_CHECKING:      # scipy is imported where it is used: not at start-up, before the first request
    from scipy.spatial import cKDTree

UNSEEN_M = 0.004            # template points farther than this from every observed point complete the cloud
LABEL_WITHIN_M = 0.012      # a cloud point takes the part of the nearest template point within this
SUPPORT_M = 0.005           # downward faces this low are the ones the object stands on


@dataclass(frozen=True)
class ShapePrior:
    """The class template in W at the fitted pose, with each point's part."""

    class_name: str
    points_W: np.ndarray
    normals_W: np.ndarray
    part_index: np.ndarray
    parts: tuple[str, ...]
    fit_error_m: float
    tree: cKDTree

    @property
    def height_m(self) -> float:
        """How tall the fitted template stands (m)."""
        return float(self.points_W[:, 2].max() - self.points_W[:, 2].min())

    def part_points(self, part: str) -> np.ndarray:
        """The template's points on `part`, seen or not (W)."""
        return self.points_W[self.part_index == self.parts.index(part)]

    def labels(self, points_W: np.ndarray) -> np.ndarray:
        """(N,) part index of each point (nearest template point), -1 farther than LABEL_WITHIN_M."""
        distances, index = self.tree.query(points_W)
        labels = self.part_index[index].copy()
        labels[distances > LABEL_WITHIN_M] = -1
        return labels

    def on_part(self, points_W: np.ndarray, part: str) -> np.ndarray:
        """(N,) whether each point lies on `part` (see `labels`)."""
        return self.labels(points_W) == self.parts.index(part)

    def complete(self, points: np.ndarray, normals: np.ndarray, table: TablePlane) -> ObjectCloud:
        """The observed points plus the template's points where nothing was seen, but for the faces the
        object rests on (no finger reaches under it: they would only pair with the top as grasps from below)."""
        # Seen: an observed point close by that faces the same way (a thin blade's sides lie within
        # millimetres of its top, but the camera saw only the top).
        from scipy.spatial import cKDTree
        distances, index = cKDTree(points).query(self.points_W, k=8, distance_upper_bound=UNSEEN_M)
        close = np.isfinite(distances)
        facing = np.einsum("nkj,nj->nk", normals[np.minimum(index, len(points) - 1)], self.normals_W) > 0.5
        unseen = ~np.any(close & facing, axis=1)
        resting = (self.normals_W @ table.normal < -0.7) & (table.height(self.points_W) < SUPPORT_M)
        unseen &= ~resting
        return ObjectCloud(np.vstack([points, self.points_W[unseen]]),
                           np.vstack([normals, self.normals_W[unseen]]),
                           np.concatenate([np.ones(len(points), bool), np.zeros(int(unseen.sum()), bool)]))


def instance_from_mask(points_W: np.ndarray, mask: np.ndarray, table: TablePlane) -> Instance:
    """An `Instance` of the frame's valid points under a mask (colours unknown)."""
    selected = points_W[mask]
    valid = np.all(np.isfinite(selected), axis=1)
    v, u = np.nonzero(mask)
    keep = np.zeros(mask.shape, bool)
    keep[v[valid], u[valid]] = True
    points = selected[valid]
    return Instance(0, keep, mask_box(keep), points, table.height(points), np.zeros((len(points), 3), np.uint8))


def fit_shape_prior(class_name: str | None, points_W: np.ndarray, mask: np.ndarray,
                    table: TablePlane, fit=None, catalog=None, shape_only: bool = False) -> ShapePrior | None:
    """The fitted template of the selected object, or None (no catalog class, or a loose fit).

    `fit`: the template already fitted to these points (the selection's `object_fit`), else fitted here;
    `catalog`: the classes the robot knows (default: the shipped ones); `shape_only`: the class is only the
    shape of an object of no known class (the selection's `shape_class`), so its surface is one part, `body`.
    """
    from scipy.spatial import cKDTree

    from handover_drake.perception.parts import fit_object_frame

    cls = (catalog or load_catalog()).classes.get(class_name or "")
    if cls is None:
        return None
    instance = instance_from_mask(points_W, mask, table)
    if len(instance.points_W) < 30:
        return None
    same_table = fit is not None and np.allclose(fit.table.normal, table.normal, atol=1e-9) \
        and abs(fit.table.offset - table.offset) < 1e-9
    fit = fit if same_table else fit_object_frame(instance, table, cls)
    if fit.error_m > MAX_FIT_ERROR_M:
        return None
    template = dense_surface(cls)
    points, normals = fit.to_world(template.points, template.normals)
    if shape_only:
        return ShapePrior(cls.name, points, normals, np.zeros(len(points), dtype=template.part_index.dtype),
                          ("body",), fit.error_m, cKDTree(points))
    return ShapePrior(cls.name, points, normals, template.part_index, template.parts, fit.error_m, cKDTree(points))
