"""Held-out set 3 for `evaluate --protocol novel-objects`: 19 household scans of the Columbia grasp
database (github.com/CURG-BCI/object_models, models/cgdb/robert_data_unique: ASCII VTK, millimetres),
none a shipped class nor in held-out sets 1-2. The rule, fixed before any run: each mesh in its likeliest
resting pose (`trimesh.poses.compute_stable_poses`), centred in x/y, on z = 0; colours cycled
alphabetically; no mass (the loader's 500 kg/m^3), no parts, no synonyms.

    python scripts/heldout/cgdb.py GIT_DIR OUT_DIR     # GIT_DIR: a clone (or bare mirror) of object_models
    handover-drake evaluate --protocol novel-objects --catalog OUT_DIR/heldout.yaml --robot-knows --scenes 24 --seed 4
"""
import sys
from pathlib import Path

import numpy as np
import trimesh
from common import at_rest, git, write_catalog

REPO, OUT = sys.argv[1], Path(sys.argv[2])
SRC = "models/cgdb/robert_data_unique/"
OBJECTS = {  # class name (the person's word) -> source file
    "cereal_box": "cheerios_14oz.vtk",
    "wipes_canister": "clorox_disinfecting_wipes_35.vtk",
    "cleanser_canister": "comet_lemon_fresh_bleach.vtk",
    "sugar_box": "domino_sugar_1lb.vtk",
    "soccer_ball": "brine_mini_soccer_ball.vtk",
    "softball": "champion_sports_official_softball.vtk",
    "racquetball": "penn_raquet_ball.vtk",
    "milk_carton": "milk_carton.vtk",
    "salt_shaker": "morton_salt_shaker.vtk",
    "small_stacking_cup": "play_go_rainbow_stakin_cups_1_yellow.vtk",
    "large_stacking_cup": "play_go_rainbow_stakin_cups_5_green.vtk",
    "plate": "red_metal_plate_white_speckles.vtk",
    "cleanser_bottle": "soft_scrub_2lb_4oz.vtk",
    "sponge": "sponge_with_textured_cover.vtk",
    "phone_handset": "darpaphonehandset_1000_original_coordinate_system.vtk",
    "chips_can": "pringles_original.vtk",
    "wood_block": "block_of_wood_6in.vtk",
    "toy_block": "blue_wood_block_1inx1in.vtk",
    "pudding_box": "jell-o_chocolate_flavor_pudding.vtk",
}


def read_vtk(text: str) -> trimesh.Trimesh:
    """A legacy ASCII VTK POLYDATA file's points and polygons (fanned into triangles)."""
    tok = text.split()
    i = tok.index("POINTS")
    n = int(tok[i + 1])
    points = np.array(tok[i + 3:i + 3 + 3 * n], float).reshape(n, 3)
    j = tok.index("POLYGONS")
    k, faces = j + 3, []
    for _ in range(int(tok[j + 1])):
        count = int(tok[k])
        index = [int(v) for v in tok[k + 1:k + 1 + count]]
        k += 1 + count
        faces += [[index[0], index[a], index[a + 1]] for a in range(1, count - 1)]
    return trimesh.Trimesh(points, np.array(faces), process=True)


(OUT / "meshes").mkdir(parents=True, exist_ok=True)
for name, src in sorted(OBJECTS.items()):
    mesh = read_vtk(git(REPO, "show", f"HEAD:{SRC}{src}").decode())
    mesh.apply_scale(0.001)
    at_rest(mesh)
    path = OUT / "meshes" / f"{name}.ply"
    mesh.export(path)
    ext = mesh.extents
    print(f"{name:20s} {src:55s} {ext[0]*100:5.1f} x {ext[1]*100:5.1f} x {ext[2]*100:5.1f} cm  "
          f"faces {len(mesh.faces):6d} watertight {mesh.is_watertight}", file=sys.stderr)
write_catalog(OUT, "Held-out set 3 (scripts/heldout/cgdb.py): Columbia grasp database scans", list(OBJECTS))
