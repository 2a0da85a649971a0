"""Held-out set 4 for `evaluate --protocol novel-objects`: KIT object database laser scans (Kasper, Xue and
Dillmann, IJRR 2012) as Dex-Net processed them (129 OBJ meshes of 800 faces, rescaled to 4.5 cm; a copy in
github.com/Xingyu-Lin/softgym, commit be0ab94, PyFlexRobotics/data/dex-net/kit). The rule, fixed before any run:

- every fifth of the 129 names in sorted order, from the first (26), but a name with the word cup, glass, bowl,
  can or tin (held-out sets 1-3 and the shipped catalog have those): 25;
- each at its real size: the scale that gives its convex hull the mass and principal inertia of the same scan
  in github.com/qqianfeng/gazebo-objects (objects_gazebo/kit/NAME/NAME.sdf, the hull at 100 kg/m^3): both
  agree to 0.5 % for all 25 (`SDF_INERTIA`, copied from those files);
- in its likeliest resting pose (`trimesh.poses.compute_stable_poses`), centred in x/y, on z = 0;
- kept only if a 2F-85 could take it across at rest: the narrower side of its resting footprint at most 80 mm
  (the 85 mm stroke less the planner's 4 mm width margin, rounded down). 10 of the 25 pass (set 3 counted
  half its episodes on objects wider than that);
- named by its KIT name in words, a leading colour word dropped (colours are assigned: cycled alphabetically
  over the shipped list); no mass (the loader's 500 kg/m^3), no parts, no synonyms.

    python scripts/heldout/kit.py GIT_DIR OUT_DIR     # GIT_DIR: a clone (or bare mirror) of softgym
    handover-drake evaluate --protocol novel-objects --catalog OUT_DIR/heldout.yaml --robot-knows --scenes 20 --seed 5
"""
import re
import sys
from pathlib import Path

import numpy as np
import trimesh
from common import at_rest, git, hull_scales, write_catalog

REPO, OUT = sys.argv[1], Path(sys.argv[2])
COMMIT, SRC = "be0ab948a21ea5bff2becb8efc4c1ba488d1cab3", "PyFlexRobotics/data/dex-net/kit/"
MAX_FOOTPRINT_M = 0.080
EXCLUDED = ("cup", "glass", "bowl", "can", "tin")
COLOUR_WORDS = {"red", "blue", "green", "yellow", "orange", "white", "black", "grey", "brown"}
SDF_INERTIA = {  # name: (mass kg, principal moments kg m^2), from gazebo-objects' SDF of the same scan
    "Amicelli": (0.06547265347096803, (1.3454642596078402e-04, 1.3331419707670962e-04, 4.809825128752694e-05)),
    "BroccoliSoup": (0.040575345259851556, (8.508842459351003e-05, 5.91360094235298e-05, 3.3439598696339286e-05)),
    "ChocMarshmallows": (0.24901973860892884, (1.5350940978353634e-03, 8.613989669279689e-04, 8.531822933019297e-04)),
    "ChoppedTomatoes": (0.04835309160436354, (6.436210924109998e-05, 6.420456733548709e-05, 3.439770668162257e-05)),
    "CoffeeFilters2": (0.11409031492479876, (4.504118466812173e-04, 2.6682705275197057e-04, 2.2590244048478953e-04)),
    "CoughDropsBerries": (0.03336195215740375, (5.340931100647851e-05, 3.9111164257331985e-05, 2.1543178032276465e-05)),
    "Deodorant": (0.014881786792693972, (1.1752149563072898e-05, 1.1743692409256954e-05, 3.755912408419176e-06)),
    "FennelTea": (0.04458243386360388, (8.925318429861532e-05, 8.219261413353023e-05, 2.414794586030786e-05)),
    "FruitBars": (0.05651901053836824, (2.3699586019263773e-04, 1.6493996845881392e-04, 7.72006653378442e-05)),
    "GreenSaltCylinder": (0.014397683106845267, (1.3675724864400546e-05, 1.365758304341e-05, 3.2778640794177247e-06)),
    "HotPot": (0.044198293714344236, (9.232377015670653e-05, 6.485961028436677e-05, 3.700998244251698e-05)),
    "InstantMousse": (0.04428899102380882, (1.2896098085775665e-04, 8.498307920757466e-05, 4.892211986967649e-05)),
    "JamSugar": (0.04935075820191681, (8.433870734461068e-05, 6.640748023451659e-05, 3.7680320584356016e-05)),
    "LivioClassicOil": (0.06704248541589654, (1.4238587906133626e-04, 1.1490000144209609e-04, 6.127231424803432e-05)),
    "MelforBottle": (0.08807965010652434, (3.5940461555090616e-04, 3.592585707856258e-04, 5.622785746368892e-05)),
    "NutCandy": (0.09318794359784996, (3.5640237654804195e-04, 2.4059861417008853e-04, 1.4203197262454027e-04)),
    "Paprika": (0.017044001978106245, (2.1100826482383838e-05, 2.1081081803215074e-05, 3.9411171748068346e-06)),
    "Peas": (0.04687300397490212, (6.156968243240549e-05, 6.152728386323662e-05, 3.235344618746236e-05)),
    "PotatoeStarch": (0.09599788806693478, (3.2726995458187696e-04, 2.465402178994895e-04, 1.2035708912454016e-04)),
    "SauceThickener": (0.03714403302862563, (5.3710003206688874e-05, 5.3665865117478816e-05, 1.8248291489596405e-05)),
    "ShowerGel": (0.04121742717983794, (1.327894005259999e-04, 1.2389823953700386e-04, 1.68666991637808e-05)),
    "Sprayflask": (0.08620390353525628, (3.9236136567193265e-04, 3.5824673823893884e-04, 6.50844446270391e-05)),
    "TomatoSauce": (0.042191571065839435, (6.310315729246689e-05, 5.066923897406021e-05, 2.9413992348614192e-05)),
    "Wafflerolls": (0.06866073425296798, (1.3900266229666838e-04, 1.380260211751598e-04, 5.381700762210136e-05)),
    "YellowSaltCube": (0.04564207947208839, (9.390716516167117e-05, 8.791714723847858e-05, 2.423849457187626e-05)),
}


def words(name: str) -> str:
    parts = [w.lower() for w in re.findall(r"[A-Z][a-z]*|[a-z]+|[0-9]+", name)]
    if parts and parts[0] in COLOUR_WORDS:
        parts = parts[1:]
    return "_".join(parts)


def real_scale(name: str, mesh: trimesh.Trimesh) -> float:
    """The scale at which the mesh's convex hull has the scan's mass per principal inertia (density-free)."""
    scales = hull_scales(mesh, *SDF_INERTIA[name])
    assert scales.max() / scales.min() < 1.005, (name, scales)
    return float(np.median(scales))


names = sorted(Path(p).name[:-len("_800_tex.obj")] for p in git(REPO, "ls-tree", "--name-only", COMMIT, SRC).decode().split()
               if p.endswith("_800_tex.obj"))[::5]
names = [n for n in names if not set(words(n).split("_")) & set(EXCLUDED)]
(OUT / "meshes").mkdir(parents=True, exist_ok=True)
kept = []
for name in names:
    mesh = trimesh.load(trimesh.util.wrap_as_stream(git(REPO, "show", f"{COMMIT}:{SRC}{name}_800_tex.obj")),
                        file_type="obj", force="mesh")
    mesh.apply_scale(real_scale(name, mesh))
    at_rest(mesh)
    ext = mesh.extents
    keep = min(ext[0], ext[1]) <= MAX_FOOTPRINT_M
    print(f"{name:20s} {ext[0]*100:5.1f} x {ext[1]*100:5.1f} x {ext[2]*100:5.1f} cm  faces {len(mesh.faces):5d} "
          f"watertight {mesh.is_watertight!s:5s} {'kept' if keep else 'wider than the stroke at rest'}", file=sys.stderr)
    if keep:
        mesh.export(OUT / "meshes" / f"{words(name)}.ply")
        kept.append(words(name))
catalog = write_catalog(OUT, "Held-out set 4 (scripts/heldout/kit.py): KIT object database scans at their real size", kept)
print(f"{len(kept)} of {len(names)} kept: {catalog}", file=sys.stderr)
