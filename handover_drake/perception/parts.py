"""Object parts in the image: fit the class's part template to a detected instance.

For an instance detected as class c, the class's surface template (its part
meshes, in the object frame O: z up, z = 0 the resting plane) is fitted to the
instance's points: the table plane gives z, yaw, position and scale come from
ICP in the plane started at the footprint's principal axis and a coarse yaw
search (`template_fit.py`); a point belongs to part p when its nearest template
point does. When the class has no such part, words that name a region of any object
("tip", "end", "top", "bottom", "middle") fall back to geometry along the main
axis or the height; otherwise the part is absent, a defined outcome.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from handover_drake.models.catalog import ObjectClass, load_catalog
from handover_drake.perception.detector import footprint_2d, principal_axes
from handover_drake.perception.segmentation import Instance, Segmentation, TablePlane, grown, mask_box
from handover_drake.perception.template_fit import (MAX_FIT_ERROR_M, PlanarPose, fit_template, label_points, start_pose,
                                                    surface_template)

PART_SYNONYMS = {
    "grip": "handle", "handles": "handles", "hilt": "handle", "stock": "handle", "edge": "blade",
    "blades": "blades", "lid": "lid", "cover": "lid", "top": "cap", "nozzle": "head", "sprayer": "head",
    "leaf": "leaves", "jaw": "jaws", "wing": "wings", "neck": "cap", "mouth": "rim", "lip": "rim",
    "point": "tip", "shank": "shaft", "rod": "shaft", "face": "head", "pan": "pan", "bottle": "bottle",
    "bowl": "pan", "container": "body", "barrel": "body", "trigger": "trigger", "button": "trigger",
}
TOUCH_PX = 3           # pieces of one object touch within this many pixels
GEOMETRIC_PARTS = {"tip", "end", "point", "front", "back", "top", "bottom", "base", "middle", "center", "centre"}
# An object no template knows, by its shape: a thin appendage ("the handle") against its bulk ("the body").
APPENDAGE_WORDS = {"handle", "handles", "grip", "hilt", "shaft", "stem", "stick", "arm", "neck", "rod", "shank"}
BULK_WORDS = {"body", "head", "bulk", "container", "barrel", "blade", "face"}
TOP_WORDS = {"lid", "cap", "cover"}      # on an object no template knows: its top
SLICES = 14              # across-widths measured in this many slices along the main axis
THIN = 0.55              # a slice narrower than this share of the widest is thin
APPENDAGE_SHARE = (0.15, 0.9)    # the thin run at one end spans this share of the length


@dataclass(frozen=True)
class PartRegion:
    """Where a named part lies on an instance; `mask` is None when the object has no such part."""

    name: str                      # the part as asked ("grip")
    part: str | None               # the catalog part it maps to ("handle"), or the geometric region
    mask: np.ndarray | None
    box: tuple[int, int, int, int] | None
    points_W: np.ndarray | None
    method: str                    # "template", "geometry", "shape" (an unknown object's) or "absent"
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
    error_m: float                 # mean distance of the instance's points to the fitted surface
    pose: PlanarPose

    def to_object(self, points_W: np.ndarray) -> np.ndarray:
        d = points_W - self.origin_W
        return np.column_stack([d @ self.x_W, d @ self.y_W, d @ self.z_W]) / self.scale

    def to_world(self, points_O: np.ndarray, normals_O: np.ndarray | None = None):
        """Template points (scale 1, O) placed in W; with normals, (points, normals)."""
        R = np.column_stack([self.x_W, self.y_W, self.z_W])
        points_W = self.origin_W + self.scale * points_O @ R.T
        return points_W if normals_O is None else (points_W, normals_O @ R.T)


def _initial_scale(xy: np.ndarray, heights: np.ndarray, cls: ObjectClass, major: np.ndarray) -> float:
    """Scale from the instance's length along its main axis and (for tall classes) its height."""
    template = cls.footprint
    _, t_major, _ = principal_axes(template)
    t_along = template @ t_major
    along = xy @ major
    scale = (along.max() - along.min()) / max(t_along.max() - t_along.min(), 1e-6)
    template_height = float(cls.aabb_max[2])
    if template_height > 0.012:       # tall enough for its height to tell the scale too
        scale = 0.5 * (scale + float(np.percentile(heights, 99.5)) / template_height)
    return float(np.clip(scale, *cls.size_range))


def fit_object_frame(instance: Instance, table: TablePlane, cls: ObjectClass) -> ObjectFrameFit:
    """Yaw, position and scale of the class's surface template that best explain the instance's points.

    Starting guesses: the footprint's principal axis matched to the template's (both ways), then
    every 30 degrees (for shapes whose principal axis misleads); each is refined by ICP in the
    table plane (`template_fit.py`).
    """
    e1, e2 = table.basis()
    xy = footprint_2d(instance, table)
    heights = instance.heights
    centre, major, _ = principal_axes(xy)
    _, t_major, _ = principal_axes(cls.footprint)
    t_minor = np.array([-t_major[1], t_major[0]])
    scale = _initial_scale(xy, heights, cls, major)
    template = surface_template(cls)
    base = np.arctan2(major[1], major[0])
    starts = []
    for yaw in [base, base + np.pi] + list(np.radians(np.arange(0.0, 360.0, 30.0))):
        a = np.array([np.cos(yaw), np.sin(yaw)])
        R = np.column_stack([a, [-a[1], a[0]]]) @ np.array([t_major, t_minor])   # template xy -> plane xy
        starts.append(start_pose(template, R, centre, scale))
    pose = fit_template(template, xy, heights, starts, cls.size_range)
    R = pose.R
    x_W = R[0, 0] * e1 + R[1, 0] * e2
    y_W = R[0, 1] * e1 + R[1, 1] * e2
    origin_W = pose.origin[0] * e1 + pose.origin[1] * e2 - table.offset * table.normal
    return ObjectFrameFit(origin_W, x_W, y_W, table.normal.copy(), pose.scale, table, pose.error_m, pose)


def _joined(instance: Instance, pieces: list[Instance], segmentation: Segmentation) -> Instance:
    mask = instance.mask.copy()
    for piece in pieces:
        mask |= piece.mask
    points = segmentation.points_W[mask]
    rgb = segmentation.image[mask] if segmentation.image is not None else np.zeros((len(points), 3), np.uint8)
    return Instance(instance.index, mask, mask_box(mask), points, segmentation.table.height(points), rgb)


def complete_instance(instance: Instance, segmentation: Segmentation, class_name: str | None,
                      on_surface_m: float = 0.006, fraction: float = 0.8, candidate_fraction: float = 0.5,
                      catalog=None) -> tuple[Instance, tuple[int, ...], ObjectFrameFit | None]:
    """The instance joined with touching instances that lie on its fitted template's surface.

    Segmentation splits an object where its colour changes (a screwdriver's grey shaft, a drill's
    black battery). A touching piece of which at least `candidate_fraction` of the points lie within
    `on_surface_m` of the class's surface fitted to the instance is a candidate, and so is one that,
    fitted together with the instance, leaves `fraction` of each on the surface (the instance alone may
    fit two ways); the candidates are joined when, fitted again together, each has at least `fraction`
    of its points on the surface.
    Returns the joined instance, the indices of the pieces joined and the template fit of the
    joined instance (None without a catalog class). `catalog`: the classes the robot knows (default: the
    shipped ones).
    """
    cls = (catalog or load_catalog()).classes.get(class_name) if class_name else None
    table = segmentation.table
    if cls is None or table is None:
        return instance, (), None
    template = surface_template(cls)
    fit = fit_object_frame(instance, table, cls)

    def on_surface(piece: Instance, pose) -> float:
        labels = label_points(template, footprint_2d(piece, table), piece.heights, pose, within_m=on_surface_m)
        return float(np.mean(labels >= 0))

    together_fits = {}                  # piece index -> the fit of the instance and that piece together

    def explained_together(piece: Instance) -> bool:
        # The instance alone may fit two ways equally well (a flashlight's body, a cylinder, either way
        # round: the fit put the head at its tail and the head's piece off the surface): fitted together,
        # the two must both lie on the surface, and the fit be one the prior trusts.
        together = together_fits[piece.index] = fit_object_frame(_joined(instance, [piece], segmentation), table, cls)
        return together.error_m <= MAX_FIT_ERROR_M and on_surface(instance, together.pose) >= fraction \
            and on_surface(piece, together.pose) >= fraction

    around = grown(instance.mask, TOUCH_PX)
    touching = [other for other in segmentation.instances
                if other.index != instance.index and len(other.points_W) and (around & other.mask).any()]
    candidates = [other for other in touching
                  if on_surface(other, fit.pose) >= candidate_fraction or explained_together(other)]
    if not candidates:
        return instance, (), fit
    whole = _joined(instance, candidates, segmentation)
    # One piece joined by its joint fit: that fit is already the whole's (the same points, the same fit).
    whole_fit = together_fits.get(candidates[0].index) if len(candidates) == 1 else None
    whole_fit = whole_fit or fit_object_frame(whole, table, cls)
    kept = [piece for piece in candidates if on_surface(piece, whole_fit.pose) >= fraction]
    if not kept:       # the joint fit went astray: keep the pieces the first fit already explains well
        kept = [piece for piece in candidates if on_surface(piece, fit.pose) >= fraction]
    if not kept:
        return instance, (), fit
    if len(kept) < len(candidates):
        whole = _joined(instance, kept, segmentation)
        whole_fit = fit_object_frame(whole, table, cls)
    return whole, tuple(piece.index for piece in kept), whole_fit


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


def shape_parts(instance: Instance, table: TablePlane) -> tuple[np.ndarray, np.ndarray] | None:
    """(appendage, bulk) point masks of an object by its shape seen from above: the run of slices along its
    main axis, from one end, narrower than `THIN` of its widest (a mug's handle, a hammer's or a spatula's
    handle), else a neck between two bulks (`_neck`: a drill on its side), and the rest. None when no end
    narrows so and nothing between (a can, a ball, a box)."""
    xy = footprint_2d(instance, table)
    if len(xy) < 40:
        return None
    centre, major, minor = principal_axes(xy)
    along, across = (xy - centre) @ major, (xy - centre) @ minor
    lo, hi = np.percentile(along, [1, 99])
    edges = np.linspace(lo, hi, SLICES + 1)
    index = np.clip(np.searchsorted(edges, along, side="right") - 1, 0, SLICES - 1)
    widths = np.zeros(SLICES)
    for k in range(SLICES):
        inside = across[index == k]
        widths[k] = np.percentile(inside, 95) - np.percentile(inside, 5) if len(inside) >= 5 else 0.0
    thin = widths < THIN * widths.max()
    best = None
    for run in (np.cumprod(thin), np.cumprod(thin[::-1])[::-1]):          # thin slices from either end
        share = run.sum() / SLICES
        if APPENDAGE_SHARE[0] <= share <= APPENDAGE_SHARE[1] and (best is None or share > best[0]):
            best = (share, run.astype(bool))
    if best is None:
        neck = _neck(widths)
        if neck is None:
            return None
        best = (None, neck)
    appendage = best[1][index]
    return appendage, ~appendage


def _neck(widths: np.ndarray) -> np.ndarray | None:
    """The longest run of slices narrower than `THIN` of the narrower bulk on either side of it (a drill on its
    side: the handle between its barrel and its battery), spanning at least `APPENDAGE_SHARE[0]` of the length;
    None when there is none."""
    n = len(widths)
    neck = np.zeros(n, bool)
    for k in range(1, n - 1):
        neck[k] = widths[k] < THIN * min(widths[:k].max(), widths[k + 1:].max())
    best, start = None, None
    for k in range(n + 1):
        if k < n and neck[k]:
            start = k if start is None else start
            continue
        if start is not None and (best is None or k - start > best[1] - best[0]):
            best = (start, k)
        start = None
    if best is None or (best[1] - best[0]) / n < APPENDAGE_SHARE[0]:
        return None
    run = np.zeros(n, bool)
    run[best[0]:best[1]] = True
    return run


def locate_part(instance: Instance, table: TablePlane, class_name: str | None, name: str,
                fit: ObjectFrameFit | None = None, catalog=None) -> PartRegion:
    """The region of part `name` on an instance detected as `class_name` (`fit`: its template fit, if made;
    `catalog`: the classes the robot knows, default the shipped ones)."""
    word = name.lower().strip()
    cls = (catalog or load_catalog()).classes.get(class_name) if class_name else None
    part = map_part_name(cls, word) if cls is not None else None
    if cls is not None and part is not None:
        fit = fit or fit_object_frame(instance, table, cls)
        template = surface_template(cls)
        labels = label_points(template, footprint_2d(instance, table), instance.heights, fit.pose)
        keep = labels == template.parts.index(part)
        region = _region(instance, keep)
        if region is not None:
            return PartRegion(name, part, region[0], region[1], instance.points_W[keep], "template",
                              f"template fit (surface error {1000 * fit.error_m:.1f} mm)")
    if cls is None and word in TOP_WORDS:
        word = "top"                 # an object the robot does not know: its lid, cap or cover is its top
    if word in GEOMETRIC_PARTS or PART_SYNONYMS.get(word) in GEOMETRIC_PARTS:
        keep = geometric_part(instance, table, word)
        region = _region(instance, keep)
        if region is not None:
            return PartRegion(name, word, region[0], region[1], instance.points_W[keep], "geometry",
                              f"the {word} along the object's main axis / height")
    if cls is None and (word in APPENDAGE_WORDS | BULK_WORDS):
        split = shape_parts(instance, table)
        if split is None:
            return PartRegion(name, None, None, None, None, "absent",
                              f"no {name!r} found on an object the robot does not know: no end of it narrows "
                              "to a handle")
        keep = split[0] if word in APPENDAGE_WORDS else split[1]
        region = _region(instance, keep)
        if region is not None:
            return PartRegion(name, word, region[0], region[1], instance.points_W[keep], "shape",
                              f"the {'thin end' if word in APPENDAGE_WORDS else 'bulk'} of an object the robot "
                              "does not know, by its width along its length")
    what = class_name.replace("_", " ") if class_name else None
    if cls is not None and part is not None:
        return PartRegion(name, part, None, None, None, "absent",
                          f"the {part} of the {what} is not visible from the camera")
    if cls is None:
        return PartRegion(name, None, None, None, None, "absent",
                          f"no {name!r} found on an object the robot does not know (its parts are unknown)")
    return PartRegion(name, None, None, None, None, "absent",
                      f"a {what} has no {name!r} (its parts: {', '.join(cls.parts)})")
