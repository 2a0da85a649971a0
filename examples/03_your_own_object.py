"""Your own object on the table, and the robot handing it over: a mesh, a catalog file, a scenario.

    python examples/03_your_own_object.py [--out out/own_object] [--unknown]

Writes a mesh (a mallet made of two trimesh primitives; use your own OBJ, STL, PLY or glTF), a
catalog file naming its parts by boxes, and a scenario that places it among shipped objects; checks
the catalog as `handover-drake catalog check` does, then runs one handover of it. `--unknown` makes
the mallet an object the robot does not know (`robot_knows: false`): the person says "that one"
and gaze alone picks it.
"""

import argparse
from pathlib import Path

import numpy as np
import trimesh

from handover_drake.cli.catalog import describe
from handover_drake.diagram import HandoverRequest
from handover_drake.evaluation.episode import run_episode
from handover_drake.models.catalog import load_catalog
from handover_drake.models.user_catalog import read_catalog_file
from handover_drake.scenario import load_scenario

CATALOG = """classes:
  mallet:
    mesh: mallet.obj
    mass_kg: 0.35
    standard_part: handle
    synonyms: [wooden mallet]
    colours: {{brown: {{main: brown}}}}
    parts:
      head: {{box_min: [0.089, -0.07, -0.01], box_max: [0.15, 0.07, 0.06]}}
      handle: {{box_min: [-0.14, -0.02, -0.01], box_max: [0.089, 0.02, 0.03]}}
    robot_knows: {knows}
"""
SCENARIO = """catalogs: [objects.yaml]
objects:
  - {class_name: mallet, xy: [0.0, 0.05], yaw_deg: 30}
  - {class_name: mug, xy: [-0.14, -0.12], yaw_deg: 90}
  - {class_name: banana, xy: [0.15, -0.12]}
  - {class_name: spray_bottle, xy: [-0.15, 0.15]}
"""


def write_mallet(path: Path) -> None:
    """A handle (a 22 cm cylinder lying along x) and a head (a box), resting on z = 0, in metres."""
    handle = trimesh.creation.cylinder(radius=0.012, height=0.22,
                                       transform=trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    handle.apply_translation([-0.02, 0, 0.012])
    head = trimesh.creation.box([0.05, 0.12, 0.05])
    head.apply_translation([0.115, 0, 0.025])
    trimesh.util.concatenate([handle, head]).export(path)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/own_object", help="where the files go (default: %(default)s)")
    parser.add_argument("--unknown", action="store_true", help="the robot does not know the mallet")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_mallet(out / "mallet.obj")
    (out / "objects.yaml").write_text(CATALOG.format(knows="false" if args.unknown else "true"))
    (out / "scenario.yaml").write_text(SCENARIO)
    shipped = load_catalog()
    for report in read_catalog_file(out / "objects.yaml", shipped.named_colours, set(shipped.classes))[1]:
        print(describe(report))
    scenario = load_scenario(out / "scenario.yaml")
    command = "Give me that one." if args.unknown else "Hand me the mallet, I want to hold the handle."
    print(f'The person looks at the mallet and says "{command}"')
    result, _, _ = run_episode(scenario, HandoverRequest(command, "obj0_mallet", "handle"))
    print(f"selected {result.selected} (correct: {result.selected_correct}); grasp found: {result.grasp_ok}; "
          f"the handle left free: {result.part_left_free}")
    print(f"outcome: {result.outcome}")


if __name__ == "__main__":
    main()
