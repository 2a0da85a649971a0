"""How well selection's object completion lands on the true objects, scene by scene (evaluation: the true poses
and label images are read here only to judge).

For every object in view, its largest segment is completed (`parts.complete_instance` with its true class): the
pieces of the same object joined or left out, neighbours joined, and the fitted template against the true pose
(mean distance of the posed template's points to the truly posed template; more than 6 mm is off).

    python scripts/surveys/object_fits.py FIRST_SEED COUNT      # e.g. 110360 40 (the e2e scenes of --seed 40)
"""
import sys
from collections import Counter

from scipy.spatial import cKDTree

from handover_drake.models.catalog import load_catalog
from handover_drake.perception.parts import complete_instance
from handover_drake.perception.segmentation import segment
from handover_drake.perception.template_fit import MAX_FIT_ERROR_M, dense_surface
from handover_drake.person.scene_truth import camera_frame, objects_in_view
from handover_drake.scenario import load_scenario, with_overrides
from handover_drake.settings import intrinsics

OFF_M = 0.006

catalog = load_catalog()
first, count = int(sys.argv[1]), int(sys.argv[2])
counts, worst = Counter(), []
for seed in range(first, first + count):
    scenario = with_overrides(load_scenario(None), seed=seed)
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    segmentation = segment(rgb, depth, intrinsics(scenario), X_WC)
    placed = {o.name: o for o in station.objects}
    for truth in objects_in_view(station, labels):
        largest = max(segmentation.instances, key=lambda i: (i.mask & truth.mask).sum(), default=None)
        if truth.mask.sum() < 200 or largest is None or (largest.mask & truth.mask).sum() < 100:
            continue
        _, joined, fit = complete_instance(largest, segmentation, truth.class_name)
        own = {i.index for i in segmentation.instances
               if i.index != largest.index and (i.mask & truth.mask).sum() > 0.5 * i.mask.sum()}
        big = {i.index for i in segmentation.instances if i.index in own and i.mask.sum() > 300}
        counts["objects"] += 1
        counts["own pieces joined"] += len(set(joined) & own)
        counts["neighbours joined"] += len(set(joined) - own)
        counts["own pieces left out (> 300 px)"] += len(big - set(joined))
        if fit is None or fit.error_m > MAX_FIT_ERROR_M:
            counts["no trusted fit"] += 1
            continue
        template = dense_surface(catalog.get(truth.class_name))
        fitted = fit.to_world(template.points, template.normals)[0]
        X_WO, scale = placed[truth.name].X_WO.GetAsMatrix4(), placed[truth.name].scale
        true = template.points * scale @ X_WO[:3, :3].T + X_WO[:3, 3]
        off = float(cKDTree(true).query(fitted)[0].mean())
        if off > OFF_M:
            counts["trusted fits off the true pose"] += 1
            worst.append((seed, truth.class_name, round(off * 1000, 1)))
for key, value in counts.items():
    print(f"{key:34s} {value}")
print("off (scene, class, mm):", worst)
