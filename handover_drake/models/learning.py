"""What the robot learns of a registered class (a user catalog's mesh class): its detector descriptors,
from renders of the class as the shipped classes' were learned (`evaluation/train_detector.py`).

Training is the one place ground truth labels perception's input: each segment of a render is labelled by
the true object it overlaps most. What is learned is cached beside the class's processed mesh.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from handover_drake.perception.detector import FEATURE_NAMES, instance_features
from handover_drake.perception.segmentation import segment
from handover_drake.person.scene_truth import camera_frame, objects_in_view
from handover_drake.scenario import Scenario, load_scenario
from handover_drake.scenes import SceneError
from handover_drake.settings import intrinsics


def labelled_segments(scenario: Scenario, min_iou: float = 0.5):
    """(features, class names) of one scene's segments matched to ground truth."""
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    segmentation = segment(rgb, depth, intrinsics(scenario), X_WC)
    truth = objects_in_view(station, labels)
    features, names = [], []
    for instance in segmentation.instances:
        ious = [(instance.mask & o.mask).sum() / (instance.mask | o.mask).sum() for o in truth]
        if ious and max(ious) >= min_iou:
            features.append(instance_features(instance, segmentation.table))
            names.append(truth[int(np.argmax(ious))].class_name)
    return features, names


LEARN_SCENES = 12          # renders a registered class is learned from, three instances in each
LEARN_SEED = 7000          # their scene seeds (the shipped model's are 5000-5119, the evaluations' below 5000)
LEARN_LAYOUTS = ((3, 3), (2, 2), (1, 2), (1, 0))   # (copies of the class, shipped objects beside), first that fits


def learned_class_features(cls, scenes: int = LEARN_SCENES) -> np.ndarray:
    """(K, F) descriptors of a registered class's segments, learned as the shipped classes were: the class
    three times (its colours, sizes and turns drawn) among three shipped objects per scene, rendered and
    segmented as perception does, each segment labelled by the true object it overlaps. Cached beside the
    class's processed mesh (about 1 s a scene here); the scenes hold its own catalog file."""
    from handover_drake.models.catalog import load_catalog
    from handover_drake.scenario import SceneRandomizerConfig

    key = hashlib.sha256(json.dumps({"colours": cls.colours, "size": list(cls.size_range), "scenes": scenes,
                                     "seed": LEARN_SEED, "features": len(FEATURE_NAMES)},
                                    sort_keys=True).encode()).hexdigest()[:12]
    path = Path(cls.asset_dir) / f"detector_features_{key}.npz"
    if path.exists():
        return np.load(path)["features"]
    base = dataclasses.replace(load_scenario(), catalogs=[cls.source])
    shipped = sorted(load_catalog().classes)
    rng = np.random.default_rng(LEARN_SEED)
    features = []
    for k in range(scenes):
        others = [str(c) for c in rng.choice(shipped, size=3, replace=False)]
        # A large object (a cracker box lying flat) may not fit three times beside three others: fewer, then.
        for copies, beside in LEARN_LAYOUTS:
            scene = SceneRandomizerConfig(seed=LEARN_SEED + k, count=copies + beside,
                                          classes=[cls.name] * copies + others[:beside])
            try:
                found, names = labelled_segments(dataclasses.replace(base, scene=scene, objects=[]))
                break
            except SceneError:
                continue
        else:
            raise ValueError(f"class {cls.name!r}: it does not fit on the table even alone")
        features += [f for f, n in zip(found, names) if n == cls.name]
    if not features:
        raise ValueError(f"class {cls.name!r}: no segment of it was found in {scenes} renders (too small, or "
                         "the colour of the table?)")
    features = np.array(features)
    np.savez_compressed(path, features=features)
    return features


def robot_detector(scenario: Scenario):
    """The detector of what the robot knows in a scenario: the shipped classes and each of its user classes
    with `robot_knows` (their descriptors learned from renders, their names and synonyms)."""
    from handover_drake.perception.detector import CatalogDetector, InstanceClassifier
    from handover_drake.scenario import robot_catalog

    catalog = robot_catalog(scenario)
    learned = {cls.name: learned_class_features(cls) for cls in catalog.classes.values() if cls.asset_dir is not None}
    return CatalogDetector(InstanceClassifier.load().with_classes(learned), catalog=catalog)
