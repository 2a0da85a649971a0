"""Fit a class's surface template to an instance's points (yaw, position on the table, scale).

The catalog's part meshes, sampled once per class, are the template: points on
the surface at scale 1 in the object frame O (z up, z = 0 the resting plane),
each labelled with its part. An object stands on the table, so its pose has
three free coordinates in the table plane (yaw and a 2D position) and a scale.
From each starting guess, iterative closest points aligns the instance's points
(heights kept from the table plane) to the template in the plane; the fit that
leaves the observed points closest to the surface wins, then the scale is
refined around it. A point's part is the label of its nearest template point.

The template is class knowledge (the same meshes a detector would be trained
on), not the scene's ground truth: the pose comes from the depth points alone.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from handover_drake.models.catalog import OBJECTS_DIR, ObjectClass, load_catalog

if TYPE_CHECKING:      # scipy is imported where it is used: not at start-up, before the first request
    from scipy.spatial import cKDTree

MAX_FIT_ERROR_M = 0.005     # mean distance of the points to the fitted surface for the prior to be trusted

TEMPLATE_POINTS_PER_PART = 1500
COARSE_POINTS = 300                   # points used to compare the starting guesses
FINE_POINTS = 800                     # points used to refine the best few
INLIER_M = (0.05, 0.03, 0.015, 0.01)  # correspondences farther than this are dropped, per round
SCORE_CAP_M = 0.01                    # an observed point farther than this from the surface counts as 1 cm
SCALE_STEPS = 5
DENSE_SPACING_M = 0.003
DENSE_MAX_PER_PART = 12000
INSIDE_M = 0.001                      # a template point deeper than this inside a collision piece is inside
TOUCH_M = 0.0003                      # ... and one this close to a piece's face, facing into it


@dataclass(frozen=True)
class SurfaceTemplate:
    """Surface points of a class at scale 1 (O frame) and the index of each point's part."""

    points: np.ndarray          # (N, 3)
    normals: np.ndarray         # (N, 3) outward, of the faces the points lie on
    part_index: np.ndarray      # (N,) into `parts`
    parts: tuple[str, ...]
    tree: cKDTree
    top_centroid_xy: np.ndarray  # (2,) centre of what a camera above sees (the highest point per 5 mm cell)


@dataclass(frozen=True)
class PlanarPose:
    """An object's frame in table-plane coordinates: plane_xy = R @ (s * o_xy) + origin."""

    R: np.ndarray               # (2, 2) rotation, template xy -> plane xy
    origin: np.ndarray          # (2,)
    scale: float
    error_m: float              # mean distance of the observed points to the surface (capped)


def surface_template(cls: ObjectClass) -> SurfaceTemplate:
    """The class's part meshes sampled evenly by area (deterministic, cached per class)."""
    return _surface_template(*_meshes_of(cls), tuple(cls.parts))


def dense_surface(cls: ObjectClass) -> SurfaceTemplate:
    """The same surface about one point per 3 mm x 3 mm (for completing a cloud; cached per class)."""
    return _surface_template(*_meshes_of(cls), tuple(cls.parts), DENSE_SPACING_M)


def _meshes_of(cls: ObjectClass) -> tuple[str, bool]:
    """(the folder of a class's part meshes, whether they hold faces between its collision pieces): a
    shipped class's visual meshes are its pieces put together; a user's mesh is one outer surface (and its
    V-HACD pieces are hulls of concave parts, which hold the inner side of a handle's loop)."""
    if cls.asset_dir is not None:
        return cls.asset_dir, False
    return str(OBJECTS_DIR / cls.name), True


def warm_up() -> float:
    """Build every catalog class's templates (both spacings) and import Open3D now, so that the first
    request for each class does not pay for them (about 4 s once per process). Returns the seconds taken."""
    import time

    import open3d  # noqa: F401  (the table fit's RANSAC; its import alone takes about a second)

    start = time.perf_counter()
    for cls in load_catalog().classes.values():
        surface_template(cls)
        dense_surface(cls)
    return time.perf_counter() - start


def _template_key(folder: str, between_pieces: bool, parts: tuple[str, ...], spacing_m: float | None) -> str:
    """What a template is made from: the code that samples it, its numbers, and every mesh it reads."""
    import hashlib
    import inspect

    digest = hashlib.sha256()
    for source in (_sample_template, _inside_pieces):
        digest.update(inspect.getsource(source).encode())
    digest.update(repr((between_pieces, parts, spacing_m, TEMPLATE_POINTS_PER_PART, DENSE_MAX_PER_PART, INSIDE_M,
                        TOUCH_M)).encode())
    for part in parts:
        for path in [Path(folder) / f"{part}.obj", *sorted(Path(folder).glob(f"{part}_*.obj"))]:
            digest.update(path.name.encode())
            digest.update(path.read_bytes() if path.is_file() else b"-")
    return digest.hexdigest()[:32]


@functools.lru_cache(maxsize=64)
def _surface_template(folder: str, between_pieces: bool, parts: tuple[str, ...],
                      spacing_m: float | None = None) -> SurfaceTemplate:
    """A class's surface template, sampled once per machine: kept in the cache (``templates/<key>.npz``
    under `user_catalog.cache_dir`), keyed by the meshes, the numbers and the sampling code."""
    from scipy.spatial import cKDTree

    from handover_drake.models.user_catalog import cache_dir

    path = cache_dir() / "templates" / f"{_template_key(folder, between_pieces, parts, spacing_m)}.npz"
    try:
        with np.load(path) as kept:
            points, normals, labels = kept["points"], kept["normals"], kept["labels"]
    except (OSError, KeyError, ValueError):
        points, normals, labels = _sample_template(folder, between_pieces, parts, spacing_m)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            partial = path.with_suffix(f".{os.getpid()}.npz")
            np.savez(partial, points=points, normals=normals, labels=labels)
            partial.replace(path)
        except OSError:
            pass                                        # a read-only cache: sampled again next time
    cells = np.floor(points[:, :2] / 0.005).astype(np.int64)
    order = np.lexsort((-points[:, 2], cells[:, 1], cells[:, 0]))
    _, first = np.unique(cells[order], axis=0, return_index=True)
    top = points[order[first]]
    return SurfaceTemplate(points, normals, labels, parts, cKDTree(points),
                           top[:, :2].mean(axis=0))


def _sample_template(folder: str, between_pieces: bool, parts: tuple[str, ...],
                     spacing_m: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The template's points, normals and part labels, sampled from the part meshes (seeded)."""
    import trimesh

    points, normals, labels = [], [], []
    for k, part in enumerate(parts):
        mesh = trimesh.load(Path(folder) / f"{part}.obj", force="mesh")
        count = TEMPLATE_POINTS_PER_PART if spacing_m is None else \
            int(np.clip(mesh.area / spacing_m ** 2, 200, DENSE_MAX_PER_PART))
        sampled, faces = trimesh.sample.sample_surface(mesh, count, seed=k)
        points.append(np.asarray(sampled, float))
        normals.append(np.asarray(mesh.face_normals[faces], float))
        labels.append(np.full(len(sampled), k))
    points, normals, labels = np.vstack(points), np.vstack(normals), np.concatenate(labels)
    # Faces where convex pieces overlap or touch lie inside the object: only the outer surface is kept.
    if between_pieces:
        outer = ~_inside_pieces(folder, parts, points, normals)
        points, normals, labels = points[outer], normals[outer], labels[outer]
    return points, normals, labels


def _inside_pieces(folder: str, parts: tuple[str, ...], points: np.ndarray, normals: np.ndarray,
                   depth_m: float = INSIDE_M, touch_m: float = TOUCH_M) -> np.ndarray:
    """(N,) True where a point lies inside the object: deeper than `depth_m` inside one of the class's
    convex collision pieces, or on a face of one (within `touch_m` outside to `depth_m` inside) while
    facing into it. The second are the faces where two pieces touch: a can's lid resting on its body, its
    rim (14 sectors) against its lid (28 sides); their points would pair with the outer surface as grasps
    whose fingers sit inside the can."""
    import trimesh
    from scipy.spatial import ConvexHull

    inside = np.zeros(len(points), bool)
    for part in parts:
        for path in sorted(Path(folder).glob(f"{part}_*.obj")):
            equations = ConvexHull(trimesh.load(path, force="mesh").vertices).equations
            signed = points @ equations[:, :3].T + equations[:, 3]          # < 0 inside each face's plane
            nearest = np.argmax(signed, axis=1)                             # the face the point is closest to
            distance = signed[np.arange(len(points)), nearest]
            facing_in = np.einsum("ij,ij->i", normals, equations[nearest, :3]) < -0.5
            inside |= (distance < -depth_m) | ((distance <= touch_m) & facing_in)
    return inside


def _to_template(xy: np.ndarray, heights: np.ndarray, pose: PlanarPose) -> np.ndarray:
    return np.column_stack([((xy - pose.origin) @ pose.R) / pose.scale, heights / pose.scale])


def _procrustes_2d(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R and translation t minimising |R a + t - b|^2 over point pairs (rows)."""
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    h = (a - ca).T @ (b - cb)
    angle = np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return R, cb - R @ ca


def surface_error(template: SurfaceTemplate, xy: np.ndarray, heights: np.ndarray, pose: PlanarPose) -> float:
    """Mean distance of the points to the posed surface, each capped at SCORE_CAP_M (m)."""
    distances = template.tree.query(_to_template(xy, heights, pose))[0] * pose.scale
    return float(np.mean(np.minimum(distances, SCORE_CAP_M)))


def icp_in_plane(template: SurfaceTemplate, xy: np.ndarray, heights: np.ndarray, pose: PlanarPose,
                 rounds: tuple[float, ...] = INLIER_M) -> PlanarPose:
    """Refine yaw and position (scale fixed) by iterative closest points; heights stay as observed."""
    for inlier_m in rounds:
        distances, index = template.tree.query(_to_template(xy, heights, pose))
        keep = distances * pose.scale <= inlier_m
        if keep.sum() < 10:
            break
        R, t = _procrustes_2d(template.points[index[keep], :2] * pose.scale, xy[keep])
        pose = PlanarPose(R, t, pose.scale, 0.0)
    return PlanarPose(pose.R, pose.origin, pose.scale, surface_error(template, xy, heights, pose))


def _subsample(xy: np.ndarray, heights: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    if len(xy) <= count:
        return xy, heights
    pick = np.linspace(0, len(xy) - 1, count).astype(int)
    return xy[pick], heights[pick]


def start_pose(template: SurfaceTemplate, R: np.ndarray, centre_xy: np.ndarray, scale: float) -> PlanarPose:
    """A guess with rotation R that puts the template's top-view centre on the points' centre."""
    return PlanarPose(R, centre_xy - R @ (template.top_centroid_xy * scale), scale, 0.0)


def fit_template(template: SurfaceTemplate, xy: np.ndarray, heights: np.ndarray, starts: list[PlanarPose],
                 size_range: tuple[float, float], keep_best: int = 3) -> PlanarPose:
    """The best pose over the starting guesses, then over scales in `size_range` around the best few."""
    coarse_xy, coarse_h = _subsample(xy, heights, COARSE_POINTS)
    fits = sorted((icp_in_plane(template, coarse_xy, coarse_h, start) for start in starts), key=lambda p: p.error_m)
    fine_xy, fine_h = _subsample(xy, heights, FINE_POINTS)
    centre = fine_xy.mean(axis=0)
    best = None
    for fit in fits[:keep_best]:
        for scale in np.unique(np.concatenate([[fit.scale], np.linspace(*size_range, SCALE_STEPS)])):
            # Rescale about the object's centre so the points stay where they were.
            origin = centre + (fit.origin - centre) * (scale / fit.scale)
            candidate = icp_in_plane(template, fine_xy, fine_h, PlanarPose(fit.R, origin, float(scale), 0.0),
                                     rounds=INLIER_M[2:])
            if best is None or candidate.error_m < best.error_m:
                best = candidate
    return best


def label_points(template: SurfaceTemplate, xy: np.ndarray, heights: np.ndarray, pose: PlanarPose,
                 within_m: float = 0.015) -> np.ndarray:
    """(N,) part index of each point's nearest template point, -1 where the surface is farther than `within_m`."""
    distances, index = template.tree.query(_to_template(xy, heights, pose))
    labels = template.part_index[index]
    labels[distances * pose.scale > within_m] = -1
    return labels
