"""Seeded tabletop scenes: N catalog objects placed on the table without overlap.

Pure numpy. Each object's footprint (the convex hull of its xy projection,
from the catalog) is scaled, turned and moved; a pose is kept when the
footprint lies inside the table (minus a margin) and is at least ``gap_m``
from every footprint placed before (separating-axis test on convex polygons).
Objects rest on their flat base, so a placement is stable by construction.
Same seed, same scene: only ``numpy.random.default_rng(seed)`` draws.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from handover_drake.models.catalog import Catalog, ObjectClass, load_catalog
from handover_drake.scenario import ObjectPlacement, Scenario, ScenarioError, SceneRandomizerConfig, catalog_of

MAX_RESTARTS = 25
PACKING_LIMIT = 0.6   # footprints may cover at most this share of the usable table


class SceneError(ScenarioError):
    """The requested scene cannot be built (e.g. too many objects for the table)."""


def footprint_in_table(obj: ObjectClass, placement: ObjectPlacement) -> np.ndarray:
    """The (K, 2) footprint polygon of a placed object in the table frame."""
    yaw = np.radians(placement.yaw_deg)
    rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    return obj.footprint * placement.scale @ rotation.T + np.asarray(placement.xy)


def polygon_area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def separation(a: np.ndarray, b: np.ndarray) -> float:
    """Largest gap along any edge normal of two convex polygons (< 0 when they overlap).

    A lower bound of their distance: if it is >= g, the polygons are at least g apart.
    """
    best = -np.inf
    for polygon in (a, b):
        edges = np.roll(polygon, -1, axis=0) - polygon
        normals = np.column_stack([edges[:, 1], -edges[:, 0]])
        lengths = np.linalg.norm(normals, axis=1)
        normals = normals[lengths > 1e-12] / lengths[lengths > 1e-12, None]
        pa, pb = a @ normals.T, b @ normals.T
        gaps = np.maximum(pb.min(axis=0) - pa.max(axis=0), pa.min(axis=0) - pb.max(axis=0))
        best = max(best, float(gaps.max()))
    return best


def _choose_classes(config: SceneRandomizerConfig, catalog: Catalog,
                    rng: np.random.Generator) -> list[tuple[str, str]]:
    """(class, colour) pairs: `copies + 1` colours of one class, then distinct other classes."""
    names = list(config.classes) or sorted(catalog.classes)
    chosen: list[tuple[str, str]] = []
    if config.copies:
        multi = [n for n in names if len(catalog.get(n).colours) >= config.copies + 1]
        if not multi:
            raise SceneError(f"scene.copies = {config.copies}: no class in the scene's classes has "
                             f"{config.copies + 1} colours")
        name = multi[rng.integers(len(multi))]
        colours = list(catalog.get(name).colours)
        for colour in rng.choice(colours, size=config.copies + 1, replace=False):
            chosen.append((name, str(colour)))
        names = [n for n in names if n != name] or [name]
    remaining = config.count - len(chosen)
    picks = rng.choice(len(names), size=remaining, replace=remaining > len(names))
    for index in picks:
        cls = catalog.get(names[index])
        colours = list(cls.colours)
        chosen.append((cls.name, colours[rng.integers(len(colours))]))
    return chosen


def randomize_scene(config: SceneRandomizerConfig, table_size_m: tuple[float, float],
                    catalog: Catalog | None = None) -> list[ObjectPlacement]:
    """Place ``config.count`` objects on the table; raise SceneError when they do not fit."""
    catalog = catalog or load_catalog()
    rng = np.random.default_rng(config.seed)
    chosen = _choose_classes(config, catalog, rng)
    half = np.asarray(table_size_m, float) / 2 - config.edge_margin_m
    usable = 4 * half[0] * half[1]
    smallest = sum(polygon_area(catalog.get(n).footprint * catalog.get(n).size_range[0]) for n, _ in chosen)
    if half.min() <= 0 or smallest > PACKING_LIMIT * usable:
        raise SceneError(f"the table ({table_size_m[0]} x {table_size_m[1]} m) is too small for "
                         f"{len(chosen)} objects: their footprints need {smallest:.3f} m^2, "
                         f"{PACKING_LIMIT:.0%} of the usable table is {PACKING_LIMIT * usable:.3f} m^2")
    # Largest first: they are the hardest to fit.
    order = sorted(range(len(chosen)), key=lambda i: -polygon_area(catalog.get(chosen[i][0]).footprint))
    tries_per_object = max(1, config.max_attempts // max(1, len(chosen)))
    for restart in range(MAX_RESTARTS):
        # After half the restarts, shrink instances to the small end of their size range.
        shrink = restart >= MAX_RESTARTS // 2
        placed: dict[int, tuple[ObjectPlacement, np.ndarray]] = {}
        for i in order:
            name, colour = chosen[i]
            cls = catalog.get(name)
            for _ in range(tries_per_object):
                candidate = ObjectPlacement(
                    class_name=name, colour=colour,
                    scale=round(float(rng.uniform(cls.size_range[0], cls.size_range[0 if shrink else 1])), 4),
                    xy=[round(float(v), 5) for v in rng.uniform(-half, half)],
                    yaw_deg=round(float(rng.uniform(-180.0, 180.0)), 3))
                polygon = footprint_in_table(cls, candidate)
                if np.any(np.abs(polygon) > half):
                    continue
                if all(separation(polygon, other) >= config.gap_m for _, other in placed.values()):
                    placed[i] = (candidate, polygon)
                    break
            else:
                break
        if len(placed) == len(chosen):
            return [placed[i][0] for i in range(len(chosen))]
    raise SceneError(f"could not place {len(chosen)} objects ({', '.join(n for n, _ in chosen)}) on the "
                     f"{table_size_m[0]} x {table_size_m[1]} m table in {MAX_RESTARTS} restarts; "
                     "lower scene.count or scene.gap_m, or try another seed")


def resolve_objects(scenario: Scenario, catalog: Catalog | None = None) -> list[ObjectPlacement]:
    """The scenario's objects: the explicit list if given, else the seeded randomizer's."""
    catalog = catalog or catalog_of(scenario)
    if scenario.objects:
        objects = [dataclasses.replace(o, colour=o.colour or next(iter(catalog.get(o.class_name).colours)))
                   for o in scenario.objects]
        polygons = [footprint_in_table(catalog.get(o.class_name), o) for o in objects]
        half = np.asarray(scenario.table.size_m) / 2
        for i, (o, polygon) in enumerate(zip(objects, polygons)):
            if np.any(np.abs(polygon) > half + 1e-9):
                raise SceneError(f"objects[{i}] ({o.class_name}) at {o.xy} hangs over the table's edge")
            for j in range(i):
                if separation(polygon, polygons[j]) < 0:
                    raise SceneError(f"objects[{i}] ({o.class_name}) overlaps objects[{j}] "
                                     f"({objects[j].class_name})")
        return objects
    return randomize_scene(scenario.scene, tuple(scenario.table.size_m), catalog)
