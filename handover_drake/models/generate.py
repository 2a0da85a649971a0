"""Regenerate the object catalog's meshes and derived geometry.

    python -m handover_drake.models.generate [--check]

For each class in ``objects/classes.yaml`` this writes, under
``objects/<class>/``: one visual OBJ per part (``<part>.obj``), one convex OBJ
per collision piece (``<part>_<k>.obj``) and ``geometry.yaml`` with what the
simulator and the scene randomizer need at scale 1: the union's volume, centre
of mass, unit-mass rotational inertia about the centre of mass (from a 1.5 mm
voxel integration of the union of pieces), axis-aligned bounds and the 2D
footprint hull. ``--check`` regenerates into memory and fails if any committed
file differs (the test suite runs the same check).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import numpy as np
import trimesh
import yaml
from scipy.spatial import ConvexHull

from handover_drake.models.shapes import SHAPES, Parts

OBJECTS_DIR = Path(__file__).resolve().parent / "objects"
VOXEL_M = 0.0015
FOOT_RADIUS_M = 0.002      # support spheres under each object (see _feet)
FOOT_PROTRUSION_M = 0.0003


def _obj_text(mesh: trimesh.Trimesh) -> str:
    """Deterministic OBJ text: vertices rounded to 0.01 mm, one flat normal per face."""
    out = io.StringIO()
    for v in mesh.vertices:
        out.write("v %.5f %.5f %.5f\n" % tuple(v))
    for n in mesh.face_normals:
        out.write("vn %.4f %.4f %.4f\n" % tuple(n))
    for k, f in enumerate(mesh.faces):
        out.write("f %d//%d %d//%d %d//%d\n" % (f[0] + 1, k + 1, f[1] + 1, k + 1, f[2] + 1, k + 1))
    return out.getvalue()


def _mass_properties(pieces: list[trimesh.Trimesh], voxel_m: float = VOXEL_M) -> dict:
    """Volume, centre of mass and unit-mass inertia of the union of convex pieces (voxels of `voxel_m`)."""
    vertices = np.vstack([p.vertices for p in pieces])
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    axes = [np.arange(a + voxel_m / 2, b, voxel_m) for a, b in zip(lo, hi)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = np.zeros(len(grid), dtype=bool)
    for piece in pieces:
        equations = ConvexHull(piece.vertices).equations
        inside |= np.all(grid @ equations[:, :3].T + equations[:, 3] <= 1e-12, axis=1)
    points = grid[inside]
    volume = len(points) * voxel_m ** 3
    com = points.mean(axis=0)
    r = points - com
    inertia = (np.eye(3) * np.sum(r * r) - r.T @ r) / len(points)
    inertia += np.eye(3) * voxel_m ** 2 / 6.0  # each voxel's own inertia
    return {"volume_m3": float(volume), "com": com, "inertia_unit_mass": inertia}


def _footprint(pieces: list[trimesh.Trimesh]) -> np.ndarray:
    xy = np.vstack([p.vertices[:, :2] for p in pieces])
    return xy[ConvexHull(xy).vertices]


def _feet(pieces: list[trimesh.Trimesh]) -> np.ndarray:
    """Up to four support points spanning the object's flat base, as (K, 3) sphere centres.

    Point contact gives one contact point per pair of geometries, so a flat base
    on the table rocks and creeps; small spheres at the corners of the base give
    it a stable multi-point support. They protrude FOOT_PROTRUSION_M below the mesh.
    """
    points = np.vstack([p.vertices for p in pieces])
    base = points[points[:, 2] < 5e-4, :2]
    hull = base[ConvexHull(base).vertices] if len(base) >= 3 else base
    centre = hull.mean(axis=0)
    if len(hull) > 4:
        first = hull[np.argmax(np.linalg.norm(hull - centre, axis=1))]
        second = hull[np.argmax(np.linalg.norm(hull - first, axis=1))]
        axis = (second - first) / np.linalg.norm(second - first)
        side = (hull - first) @ np.array([-axis[1], axis[0]])
        hull = np.array([first, second, hull[np.argmax(side)], hull[np.argmin(side)]])
    inward = centre - hull
    distance = np.linalg.norm(inward, axis=1, keepdims=True)
    hull = hull + inward / np.maximum(distance, 1e-9) * np.minimum(distance, FOOT_RADIUS_M)
    z = FOOT_RADIUS_M - FOOT_PROTRUSION_M
    return np.column_stack([hull, np.full(len(hull), z)])


def _round(values, digits: int = 7):
    return np.round(np.asarray(values, dtype=float), digits).tolist()


def build_class_files(name: str) -> dict[str, str]:
    """All files of one class as {relative path: text}."""
    parts: Parts = SHAPES[name]()
    # The mesh's lowest point at z = 0, then lifted so the support feet rest on z = 0.
    lowest = min(piece.vertices[:, 2].min() for pieces in parts.values() for piece in pieces)
    for pieces in parts.values():
        for piece in pieces:
            piece.apply_translation([0.0, 0.0, -lowest])
    feet = _feet([piece for pieces in parts.values() for piece in pieces])
    for pieces in parts.values():
        for piece in pieces:
            piece.apply_translation([0.0, 0.0, FOOT_PROTRUSION_M])
    feet[:, 2] += FOOT_PROTRUSION_M
    files: dict[str, str] = {}
    all_pieces = [piece for pieces in parts.values() for piece in pieces]
    summary_parts = {}
    for part, pieces in parts.items():
        files[f"{name}/{part}.obj"] = _obj_text(trimesh.util.concatenate(pieces))
        for k, piece in enumerate(pieces):
            files[f"{name}/{part}_{k}.obj"] = _obj_text(piece)
        vertices = np.vstack([p.vertices for p in pieces])
        summary_parts[part] = {"pieces": len(pieces), "aabb_min": _round(vertices.min(axis=0), 5),
                               "aabb_max": _round(vertices.max(axis=0), 5)}
    props = _mass_properties(all_pieces)
    vertices = np.vstack([p.vertices for p in all_pieces])
    geometry = {
        "volume_m3": round(props["volume_m3"], 9),
        "com": _round(props["com"]),
        "inertia_unit_mass": _round(props["inertia_unit_mass"], 9),
        "aabb_min": _round(vertices.min(axis=0), 5),
        "aabb_max": _round(vertices.max(axis=0), 5),
        "footprint": _round(_footprint(all_pieces), 5),
        "feet": _round(feet, 5),
        "foot_radius_m": FOOT_RADIUS_M,
        "parts": summary_parts,
    }
    header = "# Generated by `python -m handover_drake.models.generate`; do not edit.\n"
    files[f"{name}/geometry.yaml"] = header + yaml.safe_dump(geometry, sort_keys=True)
    return files


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="fail if committed files differ")
    parser.add_argument("classes", nargs="*", help="only these classes (default: all)")
    args = parser.parse_args(argv)
    declared = yaml.safe_load((OBJECTS_DIR / "classes.yaml").read_text())["classes"]
    names = args.classes or list(declared)
    unknown = sorted(set(names) - set(SHAPES))
    if unknown:
        print(f"no shape builder for: {', '.join(unknown)}", file=sys.stderr)
        return 2
    stale = []
    for name in names:
        for relative, text in build_class_files(name).items():
            path = OBJECTS_DIR / relative
            if args.check:
                if not path.exists() or path.read_text() != text:
                    stale.append(relative)
            else:
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_text(text)
        if not args.check:
            print(f"wrote {name}")
    if stale:
        print("out of date (run python -m handover_drake.models.generate): " + ", ".join(stale),
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
