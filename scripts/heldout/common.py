"""What the held-out set builders share: the resting pose and the catalog file (imported beside them)."""
from pathlib import Path

import numpy as np
import trimesh

COLOURS = ["red", "blue", "green", "lime", "yellow", "orange", "white", "black", "grey", "silver", "brown",
           "wood", "teal"]


def at_rest(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh in its likeliest resting pose (`trimesh.poses.compute_stable_poses`), centred in x/y, on z = 0."""
    transforms, probs = trimesh.poses.compute_stable_poses(mesh)
    mesh.apply_transform(transforms[int(np.argmax(probs))])
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def write_catalog(out: Path, header: str, names: list[str]) -> Path:
    """OUT/heldout.yaml: each class's mesh (meshes/NAME.ply) and one colour, cycled over `COLOURS` in sorted order."""
    lines = [f"# {header}", "classes:"]
    for k, name in enumerate(sorted(names)):
        colour = COLOURS[k % len(COLOURS)]
        lines += [f"  {name}:", f"    mesh: meshes/{name}.ply", f"    colours: {{{colour}: {{main: {colour}}}}}"]
    path = Path(out) / "heldout.yaml"
    path.write_text("\n".join(lines) + "\n")
    return path
