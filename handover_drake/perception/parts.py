"""Object parts in the image: fit the class's part template to a detected instance.

The catalog knows each part's box in the object frame O (z up, z = 0 the resting
plane). For an instance detected as class c, O is estimated from the instance's
points: the table plane gives z, the footprint's principal axis gives the yaw up
to a flip, the flip and scale are chosen by overlap of the class footprint with
the instance's; then a point belongs to part p if it falls in p's box (grown by
3 mm). When the class has no such part, words that name a region of any object
("tip", "end", "top", "bottom", "middle") fall back to geometry along the main
axis or the height; otherwise the part is absent, a defined outcome.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import cv2
import numpy as np

from handover_drake.models.catalog import ObjectClass, load_catalog
from handover_drake.perception.detector import footprint_2d, principal_axes
from handover_drake.perception.segmentation import Instance, TablePlane, mask_box

PART_SYNONYMS = {
    "grip": "handle", "handles": "handles", "hilt": "handle", "stock": "handle", "edge": "blade",
    "blades": "blades", "lid": "lid", "cover": "lid", "top": "cap", "nozzle": "head", "sprayer": "head",
    "leaf": "leaves", "jaw": "jaws", "wing": "wings", "neck": "cap", "mouth": "rim", "lip": "rim",
    "point": "tip", "shank": "shaft", "rod": "shaft", "face": "head", "pan": "pan", "bottle": "bottle",
    "bowl": "pan", "container": "body", "barrel": "body", "trigger": "trigger", "button": "trigger",
}
GEOMETRIC_PARTS = {"tip", "end", "point", "front", "back", "top", "bottom", "base", "middle", "center", "centre"}
MARGIN_M = 0.003
COVERAGE_WEIGHT = 0.1


@dataclass(frozen=True)
class PartRegion:
    """Where a named part lies on an instance; `mask` is None when the object has no such part."""

    name: str                      # the part as asked ("grip")
    part: str | None               # the catalog part it maps to ("handle"), or the geometric region
    mask: np.ndarray | None
    box: tuple[int, int, int, int] | None
    points_W: np.ndarray | None
    method: str                    # "template", "geometry" or "absent"
    reason: str = ""


@dataclass(frozen=True)
class ObjectFrameFit:
    """The instance's estimated object frame: points in W -> O coordinates."""

    origin_W: np.ndarray
    x_W: np.ndarray
    y_W: np.ndarray
    z_W: np.ndarray
    scale: float
    table: TablePlane
    overlap: float

    def to_object(self, points_W: np.ndarray) -> np.ndarray:
        d = points_W - self.origin_W
        return np.column_stack([d @ self.x_W, d @ self.y_W, d @ self.z_W]) / self.scale


def _rasterize(polygon: np.ndarray, lo: np.ndarray, cell: float, shape: tuple[int, int]) -> np.ndarray:
    image = np.zeros(shape, np.uint8)
    cv2.fillPoly(image, [np.round((polygon - lo) / cell).astype(np.int32)], 1)
    return image.astype(bool)


def fit_object_frame(instance: Instance, table: TablePlane, cls: ObjectClass, cell: float = 0.003) -> ObjectFrameFit:
    """Yaw (with flip) and scale of the class template that best overlaps the instance's footprint."""
    e1, e2 = table.basis()
    xy = footprint_2d(instance, table)
    centre, major, minor = principal_axes(xy)
    template = cls.footprint
    t_centre, t_major, _ = principal_axes(template)
    t_minor = np.array([-t_major[1], t_major[0]])
    t_along = (template - t_centre) @ t_major
    along = (xy - centre) @ major
    by_length = (along.max() - along.min()) / max(t_along.max() - t_along.min(), 1e-6)
    template_height = float(cls.aabb_max[2])
    if template_height > 0.012:       # tall enough for its height to tell the scale too
        by_height = float(np.percentile(instance.heights, 99.5)) / template_height
        scale = 0.5 * (by_length + by_height)
    else:
        scale = by_length
    scale = float(np.clip(scale, *cls.size_range))
    lo = xy.min(axis=0) - 0.05
    shape = tuple((np.ceil((xy.max(axis=0) + 0.05 - lo) / cell)).astype(int)[::-1])
    occupied = np.zeros(shape, bool)
    cells = np.floor((xy - lo) / cell).astype(int)
    occupied[cells[:, 1], cells[:, 0]] = True
    occupied = cv2.dilate(occupied.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    boxes_lo = np.array([info.aabb_min for info in cls.parts.values()]) - MARGIN_M / scale
    boxes_hi = np.array([info.aabb_max for info in cls.parts.values()]) + MARGIN_M / scale
    heights_O = instance.heights / scale
    part_grids = []
    for info in cls.parts.values():
        gx = np.arange(info.aabb_min[0], info.aabb_max[0] + 1e-9, 0.004)
        gy = np.arange(info.aabb_min[1], info.aabb_max[1] + 1e-9, 0.004)
        part_grids.append(np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2))
    base = np.arctan2(major[1], major[0])
    candidates = [base, base + np.pi] + list(np.radians(np.arange(0.0, 360.0, 15.0)))
    best, fits = None, []
    for yaw in candidates:            # the principal axis and its half turn first, then a coarse search
        a = np.array([np.cos(yaw), np.sin(yaw)])
        R = np.column_stack([a, [-a[1], a[0]]]) @ np.array([t_major, t_minor])   # template xy -> plane xy
        origin_xy = centre - (t_centre * scale) @ R.T
        polygon = (template - t_centre) * scale @ R.T + centre
        mask = _rasterize(polygon, lo, cell, shape)
        overlap = (mask & occupied).sum() / max((mask | occupied).sum(), 1)
        # How many of the instance's points the part boxes explain in this pose: a mug's handle
        # or a knife's thick handle only lands in a box when the object is turned the right way.
        p_O = np.column_stack([((xy - origin_xy) @ R) / scale, heights_O])
        inside = np.zeros(len(p_O), bool)
        for box_lo, box_hi in zip(boxes_lo, boxes_hi):
            inside |= np.all((p_O >= box_lo) & (p_O <= box_hi), axis=1)
        # A light tie-breaker: how much of each part's box the instance fills seen from above
        # (turned wrong, a frying pan's handle box lies over bare table).
        coverage = []
        for grid in part_grids:
            cells_xy = np.floor(((grid * scale) @ R.T + origin_xy - lo) / cell).astype(int)
            valid = (cells_xy[:, 0] >= 0) & (cells_xy[:, 0] < shape[1]) & (cells_xy[:, 1] >= 0) & (cells_xy[:, 1] < shape[0])
            hits = np.zeros(len(grid), bool)
            hits[valid] = occupied[cells_xy[valid, 1], cells_xy[valid, 0]]
            coverage.append(hits.mean())
        score = float(inside.mean()) + 0.5 * overlap + COVERAGE_WEIGHT * float(np.min(coverage))
        # The coarse search must beat the principal-axis fits clearly: it is for shapes whose
        # principal axis misleads (a cross-shaped toy plane), not for fine-tuning.
        margin = 0.0 if len(fits) < 2 else 0.1
        if best is None or score > best[0] + margin:
            best = (score, R, origin_xy, overlap)
        fits.append(score)
    _, R, origin_xy, overlap = best
    x_W = R[0, 0] * e1 + R[1, 0] * e2
    y_W = R[0, 1] * e1 + R[1, 1] * e2
    origin_W = origin_xy[0] * e1 + origin_xy[1] * e2 - table.offset * table.normal
    return ObjectFrameFit(origin_W, x_W, y_W, table.normal.copy(), scale, table, float(overlap))


def map_part_name(cls: ObjectClass, name: str) -> str | None:
    """The class part a requested name refers to (exact, plural, synonym, or word similarity)."""
    word = name.lower().strip()
    parts = list(cls.parts)
    for candidate in (word, word.rstrip("s"), word + "s", PART_SYNONYMS.get(word)):
        if candidate in parts:
            return candidate
    synonym = PART_SYNONYMS.get(word)
    if synonym is not None and synonym.rstrip("s") in [p.rstrip("s") for p in parts]:
        return next(p for p in parts if p.rstrip("s") == synonym.rstrip("s"))
    similar = _part_matcher(tuple(parts))(word)
    return similar


@functools.lru_cache(maxsize=64)
def _part_matcher(parts: tuple[str, ...]):
    from handover_drake.perception.detector import WordMatcher
    matcher = WordMatcher({p: [p] for p in parts}, threshold=0.75)

    def best(word: str) -> str | None:
        scores = matcher.similarities(word)
        return max(scores, key=scores.get) if scores else None

    return best


def _region(instance: Instance, keep: np.ndarray) -> tuple[np.ndarray, tuple[int, int, int, int]] | None:
    if keep.sum() < 10:
        return None
    v, u = np.nonzero(instance.mask)
    mask = np.zeros_like(instance.mask)
    mask[v[keep], u[keep]] = True
    return mask, mask_box(mask)


def geometric_part(instance: Instance, table: TablePlane, word: str) -> np.ndarray:
    """Points of a region named by position: ends along the main axis, top, bottom, middle."""
    xy = footprint_2d(instance, table)
    centre, major, _ = principal_axes(xy)
    along = (xy - centre) @ major
    lo, hi = np.percentile(along, [1, 99])
    h = instance.heights
    if word in ("top",):
        return h >= np.percentile(h, 75)
    if word in ("bottom", "base"):
        return h <= np.percentile(h, 25)
    if word in ("middle", "center", "centre"):
        return np.abs(along) <= 0.2 * (hi - lo)
    # "tip", "end", "point", "front", "back": the narrower end (a tip is thin).
    low_end, high_end = along <= lo + 0.2 * (hi - lo), along >= hi - 0.2 * (hi - lo)
    across = np.abs((xy - centre) @ np.array([-major[1], major[0]]))
    narrow_low = np.percentile(across[low_end], 90) if low_end.any() else np.inf
    narrow_high = np.percentile(across[high_end], 90) if high_end.any() else np.inf
    return low_end if narrow_low < narrow_high else high_end


def locate_part(instance: Instance, table: TablePlane, class_name: str | None, name: str) -> PartRegion:
    """The region of part `name` on an instance detected as `class_name`."""
    word = name.lower().strip()
    cls = load_catalog().classes.get(class_name) if class_name else None
    part = map_part_name(cls, word) if cls is not None else None
    if cls is not None and part is not None:
        fit = fit_object_frame(instance, table, cls)
        p_O = fit.to_object(instance.points_W)
        info = cls.parts[part]
        lo, hi = np.array(info.aabb_min) - MARGIN_M / fit.scale, np.array(info.aabb_max) + MARGIN_M / fit.scale
        keep = np.all((p_O >= lo) & (p_O <= hi), axis=1)
        region = _region(instance, keep)
        if region is not None:
            return PartRegion(name, part, region[0], region[1], instance.points_W[keep], "template",
                              f"template fit (overlap {fit.overlap:.2f})")
    if word in GEOMETRIC_PARTS or PART_SYNONYMS.get(word) in GEOMETRIC_PARTS:
        keep = geometric_part(instance, table, word)
        region = _region(instance, keep)
        if region is not None:
            return PartRegion(name, word, region[0], region[1], instance.points_W[keep], "geometry",
                              f"the {word} along the object's main axis / height")
    what = class_name.replace("_", " ") if class_name else "the object"
    if cls is not None and part is not None:
        return PartRegion(name, part, None, None, None, "absent",
                          f"the {part} of the {what} is not visible from the camera")
    parts = ", ".join(cls.parts) if cls is not None else "unknown"
    return PartRegion(name, None, None, None, None, "absent", f"a {what} has no {name!r} (its parts: {parts})")
