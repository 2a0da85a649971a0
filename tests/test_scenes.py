"""The seeded scene randomizer: reproducible, on the table, no overlaps, clear failures."""

import dataclasses

import numpy as np
import pytest

from handover_drake.models.catalog import load_catalog
from handover_drake.scenario import ObjectPlacement, SceneRandomizerConfig
from handover_drake.scenes import SceneError, footprint_in_table, randomize_scene, resolve_objects, separation

TABLE = (0.5, 0.5)


def test_same_seed_same_scene_bit_for_bit():
    config = SceneRandomizerConfig(seed=11)
    assert randomize_scene(config, TABLE) == randomize_scene(config, TABLE)
    assert randomize_scene(config, TABLE) != randomize_scene(dataclasses.replace(config, seed=12), TABLE)


@pytest.mark.parametrize("seed", range(20))
def test_objects_lie_on_the_table_without_overlap(seed):
    catalog = load_catalog()
    config = SceneRandomizerConfig(seed=seed, count=8 + seed % 3)
    scene = randomize_scene(config, TABLE, catalog)
    assert len(scene) == config.count
    polygons = [footprint_in_table(catalog.get(o.class_name), o) for o in scene]
    for i, polygon in enumerate(polygons):
        assert np.abs(polygon).max() <= 0.25 - config.edge_margin_m + 1e-9
        for j in range(i):
            assert separation(polygon, polygons[j]) >= config.gap_m - 1e-9


def test_copies_of_one_class_come_in_different_colours():
    scene = randomize_scene(SceneRandomizerConfig(seed=3, count=9, copies=2), TABLE)
    classes = [o.class_name for o in scene]
    repeated = max(set(classes), key=classes.count)
    assert classes.count(repeated) == 3
    assert len({o.colour for o in scene if o.class_name == repeated}) == 3


def test_too_many_objects_for_the_table_fail_at_once():
    with pytest.raises(SceneError, match="too small"):
        randomize_scene(SceneRandomizerConfig(seed=0, count=30), (0.3, 0.3))


def test_explicit_objects_that_overlap_are_refused(small_scenario):
    clash = dataclasses.replace(small_scenario, objects=[ObjectPlacement("mug", xy=[0, 0]),
                                                          ObjectPlacement("bowl", xy=[0.02, 0])])
    with pytest.raises(SceneError, match="overlaps"):
        resolve_objects(clash)
