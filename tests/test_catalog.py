"""The object catalog: the paper's objects, named parts, YCB masses, colours, assets."""

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from handover_drake.models import generate
from handover_drake.models.catalog import CatalogError, load_catalog, object_sdf
from handover_drake.station import make_parser

PAPER_PARTS = {"mug": {"body", "rim", "handle"}, "knife": {"handle", "blade"},
               "screwdriver": {"handle", "shaft"}, "hammer": {"handle", "head"},
               "frying_pan": {"handle", "pan"}, "flashlight": {"head", "body"},
               "scissors": {"handles", "blades"}, "mustard_bottle": {"cap", "body"},
               "power_drill": {"handle", "body"}, "spray_bottle": {"trigger", "bottle"},
               "apple": {"body", "stem"}}
PAPER_CLASSES = ["bowl", "cup", "mug", "flashlight", "banana", "power_drill", "chef_can", "fish_can",
                 "screwdriver", "scissors", "pear", "strawberry", "small_clamp", "medium_clamp",
                 "large_clamp", "mustard_bottle", "hammer", "knife", "frying_pan", "apple", "spray_bottle"]


@pytest.fixture(scope="module")
def catalog():
    return load_catalog()


def test_the_catalog_covers_the_papers_objects_with_named_parts(catalog):
    assert len(catalog.classes) >= 18
    assert set(PAPER_CLASSES) <= set(catalog.classes)
    for name, parts in PAPER_PARTS.items():
        assert parts <= set(catalog.get(name).parts), name


def test_classes_carry_masses_colours_sizes_and_synonyms(catalog):
    assert catalog.get("mug").mass_kg == pytest.approx(0.118)
    assert catalog.get("mustard_bottle").mass_kg == pytest.approx(0.603)
    assert catalog.get("power_drill").mass_kg == pytest.approx(0.895)
    for name in ("flashlight", "mug", "screwdriver", "small_clamp", "medium_clamp", "large_clamp"):
        assert len(catalog.get(name).colours) >= 2, name
    assert "windex" in catalog.get("spray_bottle").synonyms
    assert catalog.get("mug").standard_part == "handle"
    for cls in catalog.classes.values():
        lo, hi = cls.size_range
        assert 0.5 < lo <= 1.0 <= hi < 1.5, cls.name
        assert cls.volume_m3 > 0 and np.all(np.linalg.eigvalsh(cls.inertia_unit_mass) > 0), cls.name
        assert len(cls.feet) >= 3, cls.name


def test_every_class_parses_as_a_drake_model(catalog):
    plant = MultibodyPlant(0.001)
    parser = make_parser(plant)
    for k, cls in enumerate(catalog.classes.values()):
        colour = next(iter(cls.colours))
        model = parser.AddModelsFromString(object_sdf(cls, colour, 1.0, f"o{k}"), "sdf")[0]
        assert plant.GetBodyByName("body", model).default_mass() == pytest.approx(cls.mass_kg, rel=1e-4)
    plant.Finalize()


def test_unknown_class_colour_and_scale_are_clear_errors(catalog):
    with pytest.raises(CatalogError, match="unknown object class 'teapot'"):
        catalog.get("teapot")
    with pytest.raises(CatalogError, match="no colour 'plaid'"):
        object_sdf(catalog.get("mug"), "plaid", 1.0, "m")
    with pytest.raises(CatalogError, match="size range"):
        object_sdf(catalog.get("mug"), "red", 2.0, "m")


def test_committed_assets_match_the_generator():
    assert generate.main(["--check", "mug", "knife", "scissors"]) == 0


def test_a_missing_asset_is_named(catalog, tmp_path, monkeypatch):
    from handover_drake.models import catalog as catalog_module
    monkeypatch.setattr(catalog_module, "OBJECTS_DIR", tmp_path)
    with pytest.raises(CatalogError, match="missing asset .*mug"):
        object_sdf(catalog.get("mug"), "red", 1.0, "m")


def test_the_catalog_files_parse_the_same_with_libyaml_as_with_the_python_parser():
    import yaml

    from handover_drake.models.catalog import OBJECTS_DIR, YAML_LOADER

    files = [OBJECTS_DIR / "classes.yaml", *sorted(OBJECTS_DIR.glob("*/geometry.yaml"))]
    assert len(files) == 26
    for path in files:
        text = path.read_text()
        assert yaml.load(text, Loader=YAML_LOADER) == yaml.safe_load(text), path.name
