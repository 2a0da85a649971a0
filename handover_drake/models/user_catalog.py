"""User catalogs: YAML files of object classes read after the shipped catalog, each class a mesh.

A user catalog has ``classes:`` in the shipped ``classes.yaml`` schema, with a mesh in place of a
generated shape::

    classes:
      pill_bottle:
        mesh: meshes/pill_bottle.stl     # OBJ, STL, PLY, glTF/GLB, OFF: anything trimesh reads;
        scale: 0.001                     #   relative to this file; +z up, resting on z = 0, metres x scale
        mass_kg: 0.05                    # missing: the volume at 500 kg/m^3 (said in the notes)
        size_range: [1, 1]               # the default
        standard_part: body
        synonyms: [pill jar, medicine bottle]
        colours: {white: {main: white}, orange: {main: orange, accent: white}}
        parts:                           # boxes in the scaled mesh's frame (metres); a face belongs to the
          cap: {box_min: [-0.03, -0.03, 0.07], box_max: [0.03, 0.03, 0.09], colour: accent}
                                         # first part whose box holds its centroid, the rest is ``body``
        robot_knows: true                # false: in the world, not in the robot's perception

Each mesh class is turned into the shipped classes' assets (one visual OBJ per part, convex collision
pieces per part, ``geometry.yaml`` with volume, centre of mass, unit-mass inertia, bounds, footprint and
support feet) once, in a cache directory keyed by the mesh file's and the class's hash
(``$HANDOVER_DRAKE_CACHE``, default ``~/.cache/handover_drake``).

Collision pieces: each part's faces decomposed into convex pieces by V-HACD (``vhacdx``, the
decomposition trimesh uses; PyPI wheel, 0.3 MB): Drake's compliant hydroelastic geometry needs convex
meshes, and a part's convex hull would fill a mug's inside or a handle's loop. A part whose faces are
nearly convex already (95 % of its convex hull inside the mesh, watertight meshes only) or small (under
2 cm) is its hull. Pieces thinner than 1 mm in any direction are dropped (Drake refuses a degenerate
hull). Mass properties: exact from a watertight mesh (a scan's one-triangle and quad holes are filled
first); otherwise (non-watertight scans are common) from its convex hull as a solid, said in the notes.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from handover_drake.models.catalog import YAML_LOADER, Catalog, CatalogError, load_catalog, object_class

PIPELINE_VERSION = 1                # bump when the assets a mesh becomes change
DEFAULT_DENSITY_KG_M3 = 500.0
MIN_PIECE_M = 0.001                 # a collision piece thinner than this is dropped
SMALL_PART_M = 0.02                 # a part smaller than this is one convex piece
CONVEX_ENOUGH = 0.95                # a watertight part filling this much of its hull is one convex piece
MAX_PIECES = 12                     # V-HACD's pieces per part at most
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")
CLASS_KEYS = {"mesh", "scale", "mass_kg", "size_range", "standard_part", "synonyms", "colours", "parts",
              "robot_knows", "ycb"}
PART_KEYS = {"box_min", "box_max", "colour"}


def cache_dir() -> Path:
    """Where processed meshes are kept: ``$HANDOVER_DRAKE_CACHE`` or ``~/.cache/handover_drake``."""
    root = os.environ.get("HANDOVER_DRAKE_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "handover_drake"


@dataclass(frozen=True)
class MeshClassReport:
    """What loading one mesh class found, fixed and guessed (`catalog check` prints it)."""

    name: str
    source: str                      # the catalog file
    mesh: str
    size_m: tuple[float, float, float]
    mass_kg: float
    volume_m3: float
    watertight: bool
    parts: dict[str, tuple[int, int]]    # part -> (faces, collision pieces)
    inertia_kg_m2: tuple[float, float, float]   # principal moments at scale 1
    robot_knows: bool
    notes: tuple[str, ...]
    seconds: float                   # processing time (0 when read from the cache)
    cached: bool
    asset_dir: str                   # the processed meshes


class _Where:
    """Error messages that name the file, the class and the field."""

    def __init__(self, source: Path, name: str):
        self.source, self.name = source, name

    def error(self, field: str, message: str) -> CatalogError:
        return CatalogError(f"{self.source}: class {self.name!r}: {field}: {message}")


@functools.lru_cache(maxsize=8)
def catalog_with(files: tuple[str, ...] = ()) -> Catalog:
    """The shipped catalog, and the classes of each user catalog file in `files` after it (absolute paths): a
    class name defined twice is an error naming the file. Cached per tuple of files."""
    shipped = load_catalog()
    if not files:
        return shipped
    classes = dict(shipped.classes)
    for path in files:
        fields, _ = read_catalog_file(path, shipped.named_colours, set(classes))
        classes.update({name: object_class(name, **spec) for name, spec in fields.items()})
    return Catalog(classes=classes, named_colours=shipped.named_colours)


def read_catalog_file(path: str | Path, named_colours: dict[str, list[float]],
                      taken: set[str]) -> tuple[dict[str, dict], list[MeshClassReport]]:
    """({name: the class's fields for `catalog.object_class`}, reports) of one user catalog file. `taken`: class
    names already defined (the shipped catalog and earlier files); a clash is an error naming this file."""
    path = Path(path).expanduser().resolve()
    if not path.exists():
        raise CatalogError(f"catalog file not found: {path}")
    try:
        data = yaml.load(path.read_text(), Loader=YAML_LOADER)
    except yaml.YAMLError as error:
        raise CatalogError(f"{path}: malformed YAML: {error}") from None
    if not isinstance(data, dict) or not isinstance(data.get("classes"), dict) or not data["classes"]:
        raise CatalogError(f"{path}: a catalog file needs a mapping 'classes:' of at least one class")
    unknown = set(data) - {"classes"}
    if unknown:
        raise CatalogError(f"{path}: unknown top-level keys {sorted(unknown)} (a catalog file has 'classes:'; "
                           "the named colours are the shipped ones)")
    classes, reports = {}, []
    for name, spec in data["classes"].items():
        where = _Where(path, str(name))
        if not isinstance(name, str) or not name.replace("_", "").isalnum() or not name[0].isalpha():
            raise CatalogError(f"{path}: class name {name!r}: use letters, digits and underscores")
        if name in taken or name in classes:
            raise CatalogError(f"{path}: class {name!r} is already defined (a class name is defined once, "
                               "in the shipped catalog or one catalog file)")
        fields, report = _mesh_class(where, spec, named_colours)
        classes[name] = fields
        reports.append(report)
    return classes, reports


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number_list(where: _Where, field: str, value, length: int) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != length or not all(_is_number(v) for v in value):
        raise where.error(field, f"needs {length} finite numbers, got {value!r}")
    return np.asarray(value, float)


def _mesh_file(where: _Where, spec) -> tuple[Path, float]:
    """The class's mesh file (relative to its catalog file) and its scale."""
    if "mesh" not in spec:
        raise where.error("mesh", "missing: a user class is a mesh file (the generated shapes are the shipped "
                                  "classes')")
    mesh_path = (where.source.parent / str(spec["mesh"])).expanduser().resolve()
    if not mesh_path.exists():
        raise where.error("mesh", f"file not found: {mesh_path}")
    if mesh_path.suffix.lower() not in MESH_SUFFIXES:
        raise where.error("mesh", f"{mesh_path.name}: not a mesh format trimesh reads ({', '.join(MESH_SUFFIXES)})")
    scale = spec.get("scale", 1.0)
    if not _is_number(scale) or not 0 < scale < 1e3:
        raise where.error("scale", f"must be a positive number under 1000, got {scale!r}")
    return mesh_path, float(scale)


def _plain_fields(where: _Where, spec) -> dict:
    """size_range, mass_kg (None: from the volume), synonyms and robot_knows, checked."""
    size_range = tuple(_number_list(where, "size_range", spec.get("size_range", [1.0, 1.0]), 2))
    if not 0 < size_range[0] <= size_range[1]:
        raise where.error("size_range", f"needs 0 < min <= max, got {list(size_range)}")
    mass = spec.get("mass_kg")
    if mass is not None and (not _is_number(mass) or not 0 < mass < 100):
        raise where.error("mass_kg", f"must be within (0, 100) kg, got {mass!r}")
    synonyms = spec.get("synonyms", [])
    if not isinstance(synonyms, list) or not all(isinstance(s, str) and s.strip() for s in synonyms):
        raise where.error("synonyms", f"needs a list of words, got {synonyms!r}")
    robot_knows = spec.get("robot_knows", True)
    if not isinstance(robot_knows, bool):
        raise where.error("robot_knows", f"must be true or false, got {robot_knows!r}")
    return {"size_range": size_range, "mass_kg": mass, "synonyms": tuple(s.strip() for s in synonyms),
            "robot_knows": robot_knows}


def _part_boxes(where: _Where, spec) -> tuple[dict, dict[str, str]]:
    """({part: (box_min, box_max)}, {part: colour role}); `body` (the faces no box holds) is "main"."""
    part_specs = spec.get("parts") or {}
    if not isinstance(part_specs, dict):
        raise where.error("parts", f"needs a mapping part -> {{box_min, box_max}}, got {part_specs!r}")
    boxes, roles = {}, {}
    for part, box in part_specs.items():
        field = f"parts.{part}"
        if not isinstance(box, dict) or not {"box_min", "box_max"} <= set(box) or set(box) - PART_KEYS:
            raise where.error(field, f"needs {{box_min: [x, y, z], box_max: [x, y, z]}} (and an optional colour "
                                     f"role), got {box!r}")
        lo = _number_list(where, f"{field}.box_min", box["box_min"], 3)
        hi = _number_list(where, f"{field}.box_max", box["box_max"], 3)
        if np.any(hi <= lo):
            raise where.error(field, f"empty part box: box_max {hi.tolist()} must exceed box_min {lo.tolist()} "
                                     "on every axis")
        boxes[str(part)] = (lo, hi)
        roles[str(part)] = str(box.get("colour", "main"))
    roles.setdefault("body", "main")
    return boxes, roles


def _colours(where: _Where, spec, roles: dict[str, str], named_colours: dict[str, list[float]]) -> dict:
    """The colour variants, every colour a named one and every part's role given (default: grey)."""
    colours = spec.get("colours") or {"grey": {"main": "grey"}}
    if not isinstance(colours, dict) or not all(isinstance(v, dict) for v in colours.values()):
        raise where.error("colours", f"needs variant -> {{role: named colour}}, got {colours!r}")
    for variant, mapping in colours.items():
        for role, colour in mapping.items():
            if colour not in named_colours:
                raise where.error(f"colours.{variant}.{role}", f"unknown colour {colour!r}; the named colours: "
                                                              f"{', '.join(sorted(named_colours))}")
    for part, role in roles.items():
        for variant, mapping in colours.items():
            if role not in mapping and role not in named_colours:
                raise where.error(f"parts.{part}.colour", f"role {role!r} is neither a named colour nor given in "
                                                          f"colour variant {variant!r}")
    return colours


def _mesh_class(where: _Where, spec, named_colours: dict[str, list[float]]) -> tuple[dict, MeshClassReport]:
    """One class's fields for `catalog.object_class` and its report: checked field by field, then its mesh
    processed (or read from the cache)."""
    if not isinstance(spec, dict):
        raise where.error("class", f"needs a mapping of fields, got {spec!r}")
    unknown = set(spec) - CLASS_KEYS
    if unknown:
        raise where.error(", ".join(sorted(unknown)), f"unknown field (a class has: {', '.join(sorted(CLASS_KEYS))})")
    mesh_path, scale = _mesh_file(where, spec)
    plain = _plain_fields(where, spec)
    boxes, roles = _part_boxes(where, spec)
    colours = _colours(where, spec, roles, named_colours)
    geometry, report_bits = processed_mesh(where, mesh_path, scale, boxes)
    parts = sorted(geometry["parts"], key=lambda p: list(boxes).index(p) if p in boxes else len(boxes))
    standard = spec.get("standard_part", "body" if "body" in geometry["parts"] else parts[0])
    if standard not in geometry["parts"]:
        raise where.error("standard_part", f"{standard!r} is not among the parts ({', '.join(parts)})")
    notes, mass = list(report_bits["notes"]), plain["mass_kg"]
    if mass is None:
        mass = DEFAULT_DENSITY_KG_M3 * geometry["volume_m3"]
        notes.append(f"mass_kg missing: {mass:.3f} kg from the volume at {DEFAULT_DENSITY_KG_M3:g} kg/m^3")
    fields = dict(plain, ycb=spec.get("ycb"), mass_kg=float(mass), standard_part=standard, colours=colours,
                  part_roles={p: roles.get(p, "main") for p in parts}, geometry=geometry,
                  asset_dir=report_bits["asset_dir"], source=str(where.source))
    inertia = np.linalg.eigvalsh(np.asarray(geometry["inertia_unit_mass"]) * mass)
    report = MeshClassReport(
        name=where.name, source=str(where.source), mesh=str(mesh_path),
        size_m=tuple(float(v) for v in np.subtract(geometry["aabb_max"], geometry["aabb_min"])),
        mass_kg=float(mass), volume_m3=geometry["volume_m3"], watertight=report_bits["watertight"],
        parts={p: (geometry["faces"][p], geometry["parts"][p]["pieces"]) for p in parts},
        inertia_kg_m2=tuple(float(v) for v in inertia), robot_knows=plain["robot_knows"], notes=tuple(notes),
        seconds=report_bits["seconds"], cached=report_bits["cached"], asset_dir=report_bits["asset_dir"])
    return fields, report


def _class_key(mesh_path: Path, scale: float, boxes: dict) -> str:
    digest = hashlib.sha256(mesh_path.read_bytes())
    digest.update(json.dumps({"scale": scale, "version": PIPELINE_VERSION,
                              "boxes": {p: [lo.tolist(), hi.tolist()] for p, (lo, hi) in boxes.items()}},
                             sort_keys=True).encode())
    return digest.hexdigest()[:20]


def processed_mesh(where: _Where, mesh_path: Path, scale: float, boxes: dict) -> tuple[dict, dict]:
    """(geometry.yaml's fields plus each part's face count, {asset_dir, watertight, notes, seconds, cached}):
    the mesh's assets, made once and then read from the cache."""
    folder = cache_dir() / "meshes" / _class_key(mesh_path, scale, boxes)
    summary = folder / "geometry.yaml"
    if summary.exists():
        geometry = yaml.load(summary.read_text(), Loader=YAML_LOADER)
        return geometry, {"asset_dir": str(folder), "watertight": geometry["watertight"],
                          "notes": tuple(geometry["notes"]), "seconds": 0.0, "cached": True}
    start = time.perf_counter()
    files, geometry = build_mesh_files(where, mesh_path, scale, boxes)
    staging = folder.with_name(folder.name + f".{os.getpid()}.tmp")
    staging.mkdir(parents=True, exist_ok=True)
    for relative, text in files.items():
        (staging / relative).write_text(text)
    (staging / "geometry.yaml").write_text(yaml.safe_dump(geometry, sort_keys=True))
    try:
        staging.rename(folder)          # atomic: a second process that made it first wins
    except OSError:
        import shutil
        shutil.rmtree(staging, ignore_errors=True)
    return geometry, {"asset_dir": str(folder), "watertight": geometry["watertight"],
                      "notes": tuple(geometry["notes"]), "seconds": time.perf_counter() - start, "cached": False}


def _load(where: _Where, mesh_path: Path):
    import trimesh

    try:
        loaded = trimesh.load(str(mesh_path), force="mesh")
    except Exception as error:  # noqa: BLE001 - trimesh raises many kinds on a bad file
        raise where.error("mesh", f"{mesh_path.name}: unreadable ({type(error).__name__}: {error})") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise where.error("mesh", f"{mesh_path.name}: holds no triangles")
    loaded.remove_unreferenced_vertices()
    if not np.all(np.isfinite(loaded.vertices)):
        raise where.error("mesh", f"{mesh_path.name}: has vertices that are not finite numbers")
    return loaded


def _fills_hull(mesh, hull, rng: np.random.Generator, samples: int = 1500) -> float:
    """The share of a part's convex hull inside the whole (watertight) mesh, from points drawn in the hull
    (open3d's ray casting: trimesh's needs rtree)."""
    import open3d as o3d
    from scipy.spatial import ConvexHull

    lo, hi = hull.bounds
    points = rng.uniform(lo, hi, size=(samples * 3, 3))
    equations = ConvexHull(hull.vertices).equations
    points = points[np.all(points @ equations[:, :3].T + equations[:, 3] <= 0.0, axis=1)][:samples]
    if not len(points):
        return 1.0
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
                        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)))
    inside = scene.compute_occupancy(o3d.core.Tensor(points.astype(np.float32))).numpy()
    return float(np.mean(inside > 0.5))


def _convex_pieces(submesh, mesh, watertight: bool) -> tuple[list, str]:
    """Convex pieces of a part's faces (`submesh`, of the whole `mesh`) and how they were made."""
    import trimesh

    hull = submesh.convex_hull
    extent = float(np.max(submesh.extents))
    if extent < SMALL_PART_M:
        return [hull], "its convex hull (small)"
    if watertight and _fills_hull(mesh, hull, np.random.default_rng(0)) >= CONVEX_ENOUGH:
        return [hull], "its convex hull (convex)"
    try:
        import vhacdx  # noqa: F401 - trimesh's convex_decomposition needs it
    except ImportError:
        return [hull], "its convex hull (vhacdx is not installed: pip install vhacdx)"
    pieces = trimesh.decomposition.convex_decomposition(submesh, maxConvexHulls=MAX_PIECES, resolution=200000)
    pieces = [p if isinstance(p, trimesh.Trimesh) else trimesh.Trimesh(p["vertices"], p["faces"]) for p in pieces]
    return [p.convex_hull for p in pieces], f"{len(pieces)} V-HACD pieces"


def _scaled_mesh(where: _Where, mesh_path: Path, scale: float, notes: list[str]):
    """(the mesh in metres resting on z = 0, watertight, how far it was lowered): checked for volume and
    size; a scan's pin holes filled, inward faces turned out."""
    import trimesh.repair
    from scipy.spatial import ConvexHull, QhullError

    mesh = _load(where, mesh_path)
    mesh.apply_scale(scale)
    try:
        hull_volume = float(ConvexHull(mesh.vertices).volume)
    except (QhullError, ValueError):
        hull_volume = 0.0
    if hull_volume < 1e-9:
        raise where.error("mesh", f"{mesh_path.name}: zero volume (a flat or degenerate mesh; check `scale`: "
                                  f"{scale:g})")
    size = float(np.max(mesh.extents))
    if size > 1.5 or size < 0.005:
        raise where.error("scale", f"the object is {size:.3g} m across at scale {scale:g}: a hand-sized "
                                   "object is 0.5-150 cm (an STL in millimetres needs scale: 0.001)")
    lowest = float(mesh.vertices[:, 2].min())
    if abs(lowest) > 1e-4:
        notes.append(f"its lowest point was at z = {lowest * 1000:.1f} mm: moved to rest on z = 0")
    mesh.apply_translation([0.0, 0.0, -lowest])
    watertight = bool(mesh.is_watertight)
    if not watertight:                        # a scan's holes: closed where trimesh can
        filled = mesh.copy()
        trimesh.repair.fill_holes(filled)
        if filled.is_watertight:
            mesh, watertight = filled, True
            notes.append("had holes: filled (now watertight)")
    if watertight and mesh.volume < 0:
        mesh.invert()                         # faces wound inward
    if not watertight:
        notes.append("not watertight: volume, centre of mass and inertia from its convex hull (solid)")
    return mesh, watertight, lowest


def _face_parts(where: _Where, mesh, boxes: dict) -> tuple[list[str], np.ndarray]:
    """(part names, each face's index into them): the first box holding a face's centroid, else `body`."""
    centroids = mesh.triangles_center
    owner = np.full(len(mesh.faces), -1)
    names = list(boxes)
    for k, part in enumerate(names):
        lo, hi = boxes[part]
        inside = np.all((centroids >= lo) & (centroids <= hi), axis=1) & (owner < 0)
        if not inside.any():
            raise where.error(f"parts.{part}", "the box holds none of the mesh's faces (a part outside the mesh, "
                                               "or one an earlier part's box took)")
        owner[inside] = k
    if "body" not in names and np.any(owner < 0):
        names.append("body")
    owner[owner < 0] = names.index("body") if "body" in names else len(names) - 1
    return names, owner


def _collision_pieces(submesh, mesh, watertight: bool, part: str) -> tuple[list, str]:
    """A part's convex pieces (none under `MIN_PIECE_M` thick, none below the rest plane) and how made."""
    import trimesh

    pieces, how = _convex_pieces(submesh, mesh, watertight)
    kept = [p for p in pieces if np.min(p.extents) >= MIN_PIECE_M]
    if not kept:        # a thin part (a blade, a lid): one piece thickened to the minimum
        kept = [trimesh.convex.convex_hull(np.vstack([submesh.vertices, submesh.vertices + np.full(3, MIN_PIECE_M)]))]
    for piece in kept:  # hulls of voxels may dip below the rest plane: the feet carry the object
        piece.vertices[:, 2] = np.maximum(piece.vertices[:, 2], 0.0)
    dropped = f", {len(pieces) - len(kept)} under {MIN_PIECE_M * 1000:g} mm dropped" if len(kept) < len(pieces) else ""
    return kept, f"{part}: {how}{dropped}"


def _solid_properties(mesh) -> dict:
    """Volume, centre of mass and unit-mass inertia of a watertight mesh, exact."""
    volume = float(mesh.volume)
    return {"volume_m3": volume, "com": mesh.center_mass, "inertia_unit_mass": mesh.moment_inertia / max(volume, 1e-12)}


def build_mesh_files(where: _Where, mesh_path: Path, scale: float, boxes: dict) -> tuple[dict[str, str], dict]:
    """({file: text}, geometry) of one mesh class: the shipped generator's files from a user's mesh."""
    from handover_drake.models.generate import (FOOT_PROTRUSION_M, FOOT_RADIUS_M, _feet, _footprint, _obj_text,
                                                _round)

    notes: list[str] = []
    mesh, watertight, lowest = _scaled_mesh(where, mesh_path, scale, notes)
    lowered = {part: (lo - [0.0, 0.0, lowest], hi - [0.0, 0.0, lowest]) for part, (lo, hi) in boxes.items()}
    names, owner = _face_parts(where, mesh, lowered)      # boxes in the scaled mesh's frame: moved with it
    visuals, pieces, made = {}, {}, []
    for k, part in enumerate(names):
        visuals[part] = mesh.submesh([np.flatnonzero(owner == k)], append=True)
        pieces[part], how = _collision_pieces(visuals[part], mesh, watertight, part)
        made.append(how)
    faces = {part: int(len(visual.faces)) for part, visual in visuals.items()}
    feet = _feet([mesh])                                  # then everything up onto the feet
    feet[:, 2] += FOOT_PROTRUSION_M
    for item in [mesh, *visuals.values(), *(p for ps in pieces.values() for p in ps)]:
        item.apply_translation([0.0, 0.0, FOOT_PROTRUSION_M])
    texts = {}
    for part, visual in visuals.items():
        texts[f"{part}.obj"] = _obj_text(visual)
        texts.update({f"{part}_{k}.obj": _obj_text(piece) for k, piece in enumerate(pieces[part])})
    # What a non-watertight mesh encloses is unknown: its convex hull, solid.
    props = _solid_properties(mesh if watertight else mesh.convex_hull)
    notes.append("collision: " + "; ".join(made))
    geometry = {
        "volume_m3": round(float(props["volume_m3"]), 9), "com": _round(props["com"]),
        "inertia_unit_mass": _round(props["inertia_unit_mass"], 9),
        "aabb_min": _round(mesh.vertices.min(axis=0), 5), "aabb_max": _round(mesh.vertices.max(axis=0), 5),
        "footprint": _round(_footprint([mesh]), 5), "feet": _round(feet, 5), "foot_radius_m": FOOT_RADIUS_M,
        "parts": {part: {"pieces": len(pieces[part]), "aabb_min": _round(visual.vertices.min(axis=0), 5),
                         "aabb_max": _round(visual.vertices.max(axis=0), 5)} for part, visual in visuals.items()},
        "faces": faces, "watertight": watertight, "notes": notes,
    }
    return texts, geometry
