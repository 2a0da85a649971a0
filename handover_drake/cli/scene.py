"""`scene`: a (seeded) scene's objects as JSON."""

from __future__ import annotations

import json

import numpy as np

from handover_drake.cli.common import add_scenario_flags, scenario_of
from handover_drake.scenario import Scenario


def add(verbs) -> None:
    """The `scene` verb's flags."""
    scene = verbs.add_parser("scene", help="print a scene's objects as JSON",
                             description="Print the objects of the scenario's scene (or the seeded "
                                         "randomizer's): class, colour, scale, parts, mass and pose in W.")
    add_scenario_flags(scene)
    scene.set_defaults(func=run)



def run(args) -> int:
    print(json.dumps(scene_description(scenario_of(args)), indent=2))
    return 0


def scene_description(scenario: Scenario) -> dict:
    """The scene as plain data: each object's class, colour, scale, parts and pose in W."""
    from pydrake.math import RollPitchYaw

    from handover_drake.scenario import catalog_of
    from handover_drake.scenes import resolve_objects
    from handover_drake.station import object_pose, table_pose

    catalog = catalog_of(scenario)
    X_WT = table_pose(scenario)
    objects = []
    for k, placement in enumerate(resolve_objects(scenario, catalog)):
        cls = catalog.get(placement.class_name)
        X_WO = object_pose(X_WT, placement)
        objects.append({
            "name": f"obj{k}_{cls.name}", "class": cls.name, "colour": placement.colour,
            "scale": placement.scale, "parts": list(cls.parts), "standard_part": cls.standard_part,
            "mass_kg": round(cls.mass_at(placement.scale), 4),
            "xyz": np.round(X_WO.translation(), 5).tolist(),
            "rpy_deg": np.round(np.degrees(RollPitchYaw(X_WO.rotation()).vector()), 3).tolist()})
    return {"seed": scenario.scene.seed if not scenario.objects else None,
            "table": {"center_xyz": scenario.table.center_xyz, "size_m": scenario.table.size_m},
            "objects": objects}


