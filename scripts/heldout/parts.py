"""Held-out set 5 for `evaluate --protocol novel-objects`: real scans with a part a person takes hold of (a
handle or a cap), each with its part's box, so that "the person's part left free" is measured on meshes the
project did not make. The rule, fixed before any run:

- the sources: YCB scans (Google 16k, github.com/eleramp/pybullet-object-models at 57cc400, the source of
  held-out set 1) and KIT scans (Dex-Net's 800-face copies, github.com/Xingyu-Lin/softgym at be0ab94, the
  source of held-out set 4);
- YCB: each of the sixteen not in set 1 whose object has by design a part a person takes hold of: hammer,
  medium clamp (handles), mustard bottle (cap), scissors (handles); the chips can's lid is the can's own width,
  no part by shape, so it is left out. The hammer's and the clamp's visual meshes are not in the mirrored
  snapshot (its largest blobs): they are left out too, not replaced by their convex decompositions;
- KIT: each of the 129 names not among the 26 set 4 drew, whose scan is a bottle by shape: three times
  (2.5x) longer than wide, one end's slice under 75 % of the body's width (a neck) and the other at least
  90 % (`is_bottle`), and not a second scan of another (CokePlasticSmallGrasp is CokePlasticSmall again:
  one kept); each at its real size as set 4 (the scale that gives its hull the mass and
  principal inertia of the same scan in github.com/qqianfeng/gazebo-objects; the three axes agree within 1 %);
- each in its likeliest resting pose (`trimesh.poses.compute_stable_poses`), turned about z so that its
  footprint's long axis is x, centred in x/y, on z = 0;
- the parts, in that frame, along x: a cap is the narrow end up to the first of 20 slices along x whose width
  across (y) reaches 75 % of the median slice's (`cap_box`); a handle is annotated, from the scan, as the
  share of the length from the end that holds it (`HANDLES`: the scissors' finger rings, the widest end, to
  0.45 of the length, where the rings meet the pivot's shanks). Each box takes the object's whole extent
  across and up, 1 cm beyond it (a face belongs to the first box that holds its centroid);
- kept only if a 2F-85 could take it from above outside the person's part: a slice across x outside the part
  at most 80 mm wide (the 85 mm stroke less the planner's 4 mm margin, rounded down);
- named by its source's name in words; a name that is a shipped class's name or synonym takes the source's
  name as a prefix ("ycb scissors"); mass: YCB's published mass (the mass in each URDF), KIT the loader's
  500 kg/m^3 as set 4; one colour each, cycled over the shipped list in sorted order; no synonyms; the
  standard part, which the simulated person holds, is the handle or the cap.

    python scripts/heldout/parts.py YCB_GIT_DIR SOFTGYM_GIT_DIR OUT_DIR
    handover-drake evaluate --protocol novel-objects --catalog OUT_DIR/heldout.yaml --robot-knows --scenes 21 --seed 6
"""
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import trimesh
import yaml
from common import at_rest, git, hull_scales, write_catalog

YCB_REPO, KIT_REPO, OUT = sys.argv[1], sys.argv[2], Path(sys.argv[3])
YCB_COMMIT, YCB_SRC = "57cc4007607f6bcbb0a5364ccab7636faf7a91e4", "pybullet_object_models/ycb_objects/"
KIT_COMMIT, KIT_SRC = "be0ab948a21ea5bff2becb8efc4c1ba488d1cab3", "PyFlexRobotics/data/dex-net/kit/"
SET_4_DRAWN = set("Amicelli BroccoliSoup ChocMarshmallows ChoppedTomatoes CoffeeFilters2 CoughDropsBerries Deodorant "
                  "FennelTea FruitBars GreenSaltCylinder HotPot InstantMousse JamSugar LivioClassicOil MelforBottle "
                  "NutCandy Paprika Peas PotatoeStarch RedCup SauceThickener ShowerGel Sprayflask TomatoSauce "
                  "Wafflerolls YellowSaltCube".split())
YCB = {"Hammer": "handle", "MediumClamp": "handle", "MustardBottle": "cap", "Scissors": "handle"}
HANDLES = {"Scissors": ("wide", 0.45)}     # the end that holds the handle (its wider or narrower), share of length
SLICES, NECK, BODY_END, CAP_WIDTH = 20, 0.75, 0.90, 0.75
MAX_ACROSS_M, MARGIN_M = 0.080, 0.010
SDF_INERTIA = {  # name: (mass kg, principal moments kg m^2), from gazebo-objects' SDF of the same scan
    "BathDetergent": (0.06702908137088558, (2.224717226962089e-04, 2.2232367565218334e-04, 3.6103440478832204e-05)),
    "CokePlasticLarge": (0.1242627082214215, (7.163058634797565e-04, 7.161846187254631e-04, 9.298445566430796e-05)),
    "CokePlasticSmall": (0.06493714148360473, (2.4070453068599315e-04, 2.4062378717284484e-04, 3.1606811196621115e-05)),
    "HygieneSpray": (0.033280058724542184, (8.140966377296661e-05, 8.12414378610013e-05, 1.0257012179815638e-05)),
    "Shampoo": (0.03857680151762805, (1.0798802244758554e-04, 1.0122405364985622e-04, 1.4820134243253202e-05)),
    "Sprudelflasche": (0.10765333342743844, (5.732654579415252e-04, 5.723282099830893e-04, 7.399802224144747e-05)),
}


def words(name: str) -> str:
    return " ".join(w.lower() for w in re.findall(r"[A-Z][a-z]*|[a-z]+|[0-9]+", name))


def shipped_words() -> set[str]:
    classes = yaml.safe_load((Path(__file__).parents[2] / "handover_drake/models/objects/classes.yaml").read_text())
    return {w.lower() for name, spec in classes["classes"].items()
            for w in [name.replace("_", " "), *spec.get("synonyms", [])]}


def slice_widths(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Edges of `SLICES` slices along x and each slice's width across (y) of the mesh's surface."""
    points, _ = trimesh.sample.sample_surface(mesh, 30000, seed=0)
    edges = np.linspace(mesh.bounds[0, 0], mesh.bounds[1, 0], SLICES + 1)
    index = np.clip(np.searchsorted(edges, points[:, 0], side="right") - 1, 0, SLICES - 1)
    return edges, np.array([np.ptp(points[index == k, 1]) if np.any(index == k) else 0.0 for k in range(SLICES)])


def aligned(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """At rest, its footprint's long axis along x, centred in x/y, on z = 0."""
    at_rest(mesh)
    xy = mesh.vertices[:, :2] - mesh.vertices[:, :2].mean(axis=0)
    axis = np.linalg.eigh(np.cov(xy.T))[1][:, -1]
    mesh.apply_transform(trimesh.transformations.rotation_matrix(-np.arctan2(axis[1], axis[0]), [0, 0, 1]))
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def is_bottle(mesh: trimesh.Trimesh) -> bool:
    """Longer than 2.5 times its width, one end's slice a neck (< 75 % of the median) and the other the body's."""
    _, widths = slice_widths(mesh)
    ends = sorted([widths[0], widths[-1]]) / np.median(widths)
    return mesh.extents[0] >= 2.5 * mesh.extents[1] and ends[0] < NECK and ends[1] >= BODY_END


def part_span(mesh: trimesh.Trimesh, part: str, handle: tuple[str, float] | None) -> tuple[float, float]:
    """The part's x range: a cap by its neck (`CAP_WIDTH`), a handle by its annotated share of the length."""
    edges, widths = slice_widths(mesh)
    if part == "cap":
        narrow_low = widths[0] < widths[-1]
        order = range(SLICES) if narrow_low else range(SLICES - 1, -1, -1)
        body = CAP_WIDTH * np.median(widths)
        k = next(k for k in order if widths[k] >= body)
        return (edges[0], edges[k]) if narrow_low else (edges[k + 1], edges[-1])
    end, share = handle
    wide_low = widths[:SLICES // 2].max() > widths[SLICES // 2:].max()
    low = wide_low if end == "wide" else not wide_low
    lo, hi = edges[0], edges[-1]
    return (lo, lo + share * (hi - lo)) if low else (hi - share * (hi - lo), hi)


def real_scale(name: str, mesh: trimesh.Trimesh) -> float | None:
    """The scale at which the hull has the scan's mass per principal inertia; None when the axes disagree by > 1 %."""
    scales = hull_scales(mesh, *SDF_INERTIA[name])
    return float(np.median(scales)) if scales.max() / scales.min() < 1.01 else None


def candidates():
    """(source name, class words, mesh at rest and aligned, part, mass or None)."""
    for name, part in YCB.items():
        folder = f"{YCB_SRC}Ycb{name}/"
        listing = git(YCB_REPO, "ls-tree", "-l", YCB_COMMIT, folder).decode().splitlines()
        visual = next(line.split()[-1] for line in listing if re.search(r"/textured[a-z_]*\.obj$", line))
        try:
            data = git(YCB_REPO, "show", f"{YCB_COMMIT}:{visual}")
        except subprocess.CalledProcessError:
            print(f"{name:20s} its visual mesh is not in this snapshot: left out", file=sys.stderr)
            continue
        urdf = git(YCB_REPO, "show", f"{YCB_COMMIT}:{folder}model.urdf").decode()
        mass = float(re.search(r'<mass value="([0-9.]+)"', urdf).group(1))
        mesh = trimesh.load(trimesh.util.wrap_as_stream(data), file_type="obj", force="mesh")
        yield name, words(name), aligned(mesh), part, mass
    names = sorted(Path(p).name[:-len("_800_tex.obj")] for p in
                   git(KIT_REPO, "ls-tree", "--name-only", KIT_COMMIT, KIT_SRC).decode().split()
                   if p.endswith("_800_tex.obj"))
    for name in names:
        if name in SET_4_DRAWN:
            continue
        mesh = trimesh.load(trimesh.util.wrap_as_stream(git(KIT_REPO, "show", f"{KIT_COMMIT}:{KIT_SRC}{name}_800_tex.obj")),
                            file_type="obj", force="mesh")
        if not is_bottle(aligned(mesh.copy())):
            continue
        if name.endswith("Grasp") and name[:-len("Grasp")] in names:
            print(f"{name:20s} a second scan of {name[:-len('Grasp')]}: left out", file=sys.stderr)
            continue
        scale = real_scale(name, mesh) if name in SDF_INERTIA else None
        if scale is None:
            print(f"{name:20s} no real size (its scan's inertia disagrees or is not listed): left out", file=sys.stderr)
            continue
        mesh.apply_scale(scale)
        yield name, words(name), aligned(mesh), "cap", None


def main() -> None:
    taken = shipped_words()
    (OUT / "meshes").mkdir(parents=True, exist_ok=True)
    classes = {}
    for source, name, mesh, part, mass in candidates():
        source_prefix = "ycb" if source in YCB else "kit"
        if name in taken:
            name = f"{source_prefix} {name}"
        lo, hi = part_span(mesh, part, HANDLES.get(source))
        edges, widths = slice_widths(mesh)
        centres = (edges[:-1] + edges[1:]) / 2
        outside = widths[(centres < lo) | (centres > hi)]
        ext = mesh.extents
        keep = outside.size > 0 and outside.min() <= MAX_ACROSS_M
        print(f"{name:22s} {ext[0]*100:5.1f} x {ext[1]*100:5.1f} x {ext[2]*100:5.1f} cm  {part} x in "
              f"[{lo*100:+.1f}, {hi*100:+.1f}] cm  narrowest outside it {outside.min()*100 if outside.size else 0:4.1f} cm"
              f"  {'kept' if keep else 'wider than the stroke outside the part'}", file=sys.stderr)
        if not keep:
            continue
        key = name.replace(" ", "_")
        mesh.export(OUT / "meshes" / f"{key}.ply")
        (b_lo, b_hi) = mesh.bounds
        box_min = [lo - MARGIN_M if lo <= b_lo[0] + 1e-9 else lo, b_lo[1] - MARGIN_M, b_lo[2] - MARGIN_M]
        box_max = [hi + MARGIN_M if hi >= b_hi[0] - 1e-9 else hi, b_hi[1] + MARGIN_M, b_hi[2] + MARGIN_M]
        classes[key] = {"part": part, "mass": mass,
                        "box": ([round(float(v), 4) for v in box_min], [round(float(v), 4) for v in box_max])}
    fields = {key: ([f"mass_kg: {spec['mass']}"] if spec["mass"] is not None else [])
              + [f"standard_part: {spec['part']}", "parts:",
                 f"  {spec['part']}: {{box_min: {spec['box'][0]}, box_max: {spec['box'][1]}}}"]
              for key, spec in classes.items()}
    catalog = write_catalog(OUT, "Held-out set 5 (scripts/heldout/parts.py): real scans with a handle or a cap, "
                                 "their parts' boxes fixed by its rule", list(classes), fields)
    print(f"{len(classes)} kept: {catalog}", file=sys.stderr)


main()
