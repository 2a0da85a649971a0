"""What the held-out set builders share: reading a source repository, the real size of a scan, the resting pose
and the catalog file (imported beside them)."""
import subprocess
from pathlib import Path

import numpy as np
import trimesh

COLOURS = ["red", "blue", "green", "lime", "yellow", "orange", "white", "black", "grey", "silver", "brown",
           "wood", "teal"]


def git(repo: str, *args: str) -> bytes:
    """The output of `git -C repo ARGS` (a clone or a bare mirror)."""
    return subprocess.run(["git", "-C", repo, *args], capture_output=True, check=True).stdout


def hull_scales(mesh: trimesh.Trimesh, mass_kg: float, moments: tuple[float, float, float]) -> np.ndarray:
    """Per principal axis, the scale at which the mesh's convex hull has a scan's mass per principal inertia
    (density-free: inertia / mass grows as the scale squared); the three agree for the same shape."""
    hull = mesh.convex_hull
    ratio = (np.sort(moments) / mass_kg) / (np.sort(np.linalg.eigvalsh(hull.moment_inertia)) / hull.volume)
    return np.sqrt(ratio)


def at_rest(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh in its likeliest resting pose (`trimesh.poses.compute_stable_poses`), centred in x/y, on z = 0."""
    transforms, probs = trimesh.poses.compute_stable_poses(mesh)
    mesh.apply_transform(transforms[int(np.argmax(probs))])
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def write_catalog(out: Path, header: str, names: list[str], fields: dict[str, list[str]] | None = None) -> Path:
    """OUT/heldout.yaml: each class's mesh (meshes/NAME.ply), one colour, cycled over `COLOURS` in sorted order,
    and its further `fields` (YAML lines under the class, e.g. "mass_kg: 0.2")."""
    lines = [f"# {header}", "classes:"]
    for k, name in enumerate(sorted(names)):
        colour = COLOURS[k % len(COLOURS)]
        lines += [f"  {name}:", f"    mesh: meshes/{name}.ply", f"    colours: {{{colour}: {{main: {colour}}}}}"]
        lines += [f"    {line}" for line in (fields or {}).get(name, [])]
    path = Path(out) / "heldout.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path
