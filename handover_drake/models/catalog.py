"""The household object catalog: classes, parts, colours, sizes, synonyms.

``load_catalog()`` reads ``objects/classes.yaml`` (hand-written) and each class's
generated ``geometry.yaml``; ``object_sdf()`` writes the SDFormat of one instance
(a class in one colour at one scale), one visual and a set of convex compliant
hydroelastic collision pieces per part, so every part is its own geometry.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

MODELS_DIR = Path(__file__).resolve().parent
OBJECTS_DIR = MODELS_DIR / "objects"
# libyaml's parser where PyYAML was built with it (its wheels are): the same documents as its Python parser,
# 8x faster (the catalog's 26 files: 0.16 s in Python, 0.02 s).
YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
PACKAGE_NAME = "handover_drake"

# Contact parameters of the objects (compliant hydroelastic against the pads,
# point contact against the rigid table). Real plastic, wood and metal are nearly rigid
# against a gripper's rubber pads (2 MPa in the gripper model): at 5 MPa a cup's 5 mm
# wall pinched with the full 60 N sank in and never settled (Table 6: 3 of 3 cups lost);
# 50 MPa keeps the pads the soft side of every grasp.
OBJECT_HYDROELASTIC_MODULUS_PA = 5.0e7
OBJECT_DISSIPATION_S_PER_M = 5.0
OBJECT_POINT_STIFFNESS_N_PER_M = 2.0e5
OBJECT_FRICTION = 0.8


class CatalogError(ValueError):
    """A class, colour, part or asset that the catalog does not have."""


@dataclass(frozen=True)
class PartInfo:
    """One named part of a class at scale 1."""

    name: str
    colour_role: str
    pieces: int
    aabb_min: tuple[float, float, float]
    aabb_max: tuple[float, float, float]


@dataclass(frozen=True)
class ObjectClass:
    """One class of household object at scale 1 (object frame O: z up, z = 0 rest plane)."""

    name: str
    ycb: str | None
    mass_kg: float
    size_range: tuple[float, float]
    standard_part: str
    synonyms: tuple[str, ...]
    colours: dict[str, dict[str, str]]
    parts: dict[str, PartInfo]
    volume_m3: float
    com: np.ndarray
    inertia_unit_mass: np.ndarray
    aabb_min: np.ndarray
    aabb_max: np.ndarray
    footprint: np.ndarray  # (K, 2) convex hull of the object's xy projection
    feet: np.ndarray       # (F, 3) centres of the support spheres under the base
    foot_radius_m: float
    asset_dir: str | None = None   # a user class's processed mesh files (None: the package's generated ones)
    robot_knows: bool = True       # False: in the world, unknown to the robot's perception
    source: str = ""               # the user catalog file it came from ("": the shipped catalog)

    def part_rgb(self, part: str, colour: str, named: dict[str, list[float]]) -> tuple[float, float, float]:
        """The rgb of ``part`` when the instance has colour variant ``colour``."""
        role = self.parts[part].colour_role
        name = self.colours[colour].get(role, role)
        if name not in named:
            raise CatalogError(f"class {self.name!r}: part {part!r} has unknown colour {name!r}")
        return tuple(named[name])

    def check_colour(self, colour: str) -> None:
        if colour not in self.colours:
            raise CatalogError(f"class {self.name!r} has no colour {colour!r}; "
                               f"it comes in: {', '.join(self.colours)}")

    def check_scale(self, scale: float) -> None:
        lo, hi = self.size_range
        if not lo - 1e-9 <= scale <= hi + 1e-9:
            raise CatalogError(f"class {self.name!r}: scale {scale} is outside its size range [{lo}, {hi}]")

    def mass_at(self, scale: float) -> float:
        """Mass of an instance at ``scale`` (the YCB mass at scale 1, growing with volume)."""
        return self.mass_kg * scale ** 3


@dataclass(frozen=True)
class Catalog:
    """All classes and the named colours."""

    classes: dict[str, ObjectClass]
    named_colours: dict[str, list[float]]

    def get(self, name: str) -> ObjectClass:
        try:
            return self.classes[name]
        except KeyError:
            raise CatalogError(f"unknown object class {name!r}; known classes: "
                               f"{', '.join(sorted(self.classes))}") from None


def object_class(name: str, *, ycb, mass_kg: float, size_range, standard_part: str, synonyms, colours: dict,
                 part_roles: dict[str, str], geometry: dict, asset_dir: str | None = None, robot_knows: bool = True,
                 source: str = "") -> ObjectClass:
    """One class from its declared fields and its geometry (a ``geometry.yaml``'s fields)."""
    parts = {part: PartInfo(part, role, geometry["parts"][part]["pieces"],
                            tuple(geometry["parts"][part]["aabb_min"]), tuple(geometry["parts"][part]["aabb_max"]))
             for part, role in part_roles.items()}
    return ObjectClass(
        name=name, ycb=ycb, mass_kg=float(mass_kg), size_range=tuple(size_range), standard_part=standard_part,
        synonyms=tuple(synonyms), colours=colours, parts=parts, volume_m3=geometry["volume_m3"],
        com=np.array(geometry["com"]), inertia_unit_mass=np.array(geometry["inertia_unit_mass"]),
        aabb_min=np.array(geometry["aabb_min"]), aabb_max=np.array(geometry["aabb_max"]),
        footprint=np.array(geometry["footprint"]), feet=np.array(geometry["feet"]),
        foot_radius_m=float(geometry["foot_radius_m"]), asset_dir=asset_dir, robot_knows=robot_knows, source=source)


@functools.lru_cache(maxsize=1)
def load_catalog() -> Catalog:
    """Read the shipped catalog from the package's model files (cached); a scenario's user catalogs join it in
    `user_catalog.catalog_with`."""
    path = OBJECTS_DIR / "classes.yaml"
    if not path.exists():
        raise CatalogError(f"object catalog missing: {path}")
    data = yaml.load(path.read_text(), Loader=YAML_LOADER)
    classes = {}
    for name, spec in data["classes"].items():
        geometry_path = OBJECTS_DIR / name / "geometry.yaml"
        if not geometry_path.exists():
            raise CatalogError(f"class {name!r}: generated geometry missing ({geometry_path}); "
                               "run python -m handover_drake.models.generate")
        geometry = yaml.load(geometry_path.read_text(), Loader=YAML_LOADER)
        if set(geometry["parts"]) != set(spec["parts"]):
            raise CatalogError(f"class {name!r}: parts in classes.yaml {sorted(spec['parts'])} "
                               f"differ from the generated meshes {sorted(geometry['parts'])}")
        if spec["standard_part"] not in spec["parts"]:
            raise CatalogError(f"class {name!r}: standard part {spec['standard_part']!r} is not a part")
        classes[name] = object_class(name, ycb=spec["ycb"], mass_kg=spec["mass_kg"], size_range=spec["size_range"],
                                     standard_part=spec["standard_part"], synonyms=spec["synonyms"],
                                     colours=spec["colours"], part_roles=spec["parts"], geometry=geometry)
    return Catalog(classes=classes, named_colours=data["colours"])


def _mesh_uri(obj: ObjectClass, file_name: str) -> str:
    if obj.asset_dir is not None:
        path = Path(obj.asset_dir) / file_name
        if not path.exists():
            raise CatalogError(f"class {obj.name!r}: missing processed mesh {path} (remove its folder to remake it)")
        return path.as_uri()
    path = OBJECTS_DIR / obj.name / file_name
    if not path.exists():
        raise CatalogError(f"missing asset {path}")
    return f"package://{PACKAGE_NAME}/objects/{obj.name}/{file_name}"


def object_sdf(obj: ObjectClass, colour: str, scale: float, model_name: str,
               catalog: Catalog | None = None) -> str:
    """SDFormat text of one instance with body ``<model_name>`` named ``body``."""
    catalog = catalog or load_catalog()
    obj.check_colour(colour)
    obj.check_scale(scale)
    mass = obj.mass_at(scale)
    inertia = obj.inertia_unit_mass * mass * scale ** 2
    com = obj.com * scale
    s = f"{scale:.6f} {scale:.6f} {scale:.6f}"
    geometry = []
    for part in obj.parts.values():
        r, g, b = obj.part_rgb(part.name, colour, catalog.named_colours)
        geometry.append(f"""
      <visual name="{part.name}">
        <geometry><mesh><uri>{_mesh_uri(obj, part.name + '.obj')}</uri><scale>{s}</scale></mesh></geometry>
        <material><diffuse>{r:.3f} {g:.3f} {b:.3f} 1</diffuse></material>
      </visual>""")
        for k in range(part.pieces):
            geometry.append(f"""
      <collision name="{part.name}_{k}">
        <geometry><mesh><drake:declare_convex/><uri>{_mesh_uri(obj, f'{part.name}_{k}.obj')}</uri><scale>{s}</scale></mesh></geometry>
        <drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:hydroelastic_modulus>{OBJECT_HYDROELASTIC_MODULUS_PA:g}</drake:hydroelastic_modulus>
          <drake:hunt_crossley_dissipation>{OBJECT_DISSIPATION_S_PER_M:g}</drake:hunt_crossley_dissipation>
          <drake:point_contact_stiffness>{OBJECT_POINT_STIFFNESS_N_PER_M:g}</drake:point_contact_stiffness>
          <drake:mu_dynamic>{OBJECT_FRICTION}</drake:mu_dynamic>
          <drake:mu_static>{OBJECT_FRICTION}</drake:mu_static>
        </drake:proximity_properties>
      </collision>""")
    for k, foot in enumerate(obj.feet * scale):
        geometry.append(f"""
      <collision name="foot_{k}">
        <pose>{foot[0]:.6f} {foot[1]:.6f} {foot[2]:.6f} 0 0 0</pose>
        <geometry><sphere><radius>{obj.foot_radius_m:.4f}</radius></sphere></geometry>
        <drake:proximity_properties>
          <drake:point_contact_stiffness>{OBJECT_POINT_STIFFNESS_N_PER_M:g}</drake:point_contact_stiffness>
          <drake:mu_dynamic>{OBJECT_FRICTION}</drake:mu_dynamic>
          <drake:mu_static>{OBJECT_FRICTION}</drake:mu_static>
        </drake:proximity_properties>
      </collision>""")
    return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{model_name}">
    <link name="body">
      <inertial>
        <pose>{com[0]:.6f} {com[1]:.6f} {com[2]:.6f} 0 0 0</pose>
        <mass>{mass:.6f}</mass>
        <inertia>
          <ixx>{inertia[0, 0]:.4e}</ixx><iyy>{inertia[1, 1]:.4e}</iyy><izz>{inertia[2, 2]:.4e}</izz>
          <ixy>{inertia[0, 1]:.4e}</ixy><ixz>{inertia[0, 2]:.4e}</ixz><iyz>{inertia[1, 2]:.4e}</iyz>
        </inertia>
      </inertial>{''.join(geometry)}
    </link>
  </model>
</sdf>
"""
