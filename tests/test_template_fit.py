"""The class template fitted to an object's points: pose, joined pieces, completion and 3D part labels."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from handover_drake.evaluation.part_truth import PartSurfaces
from handover_drake.grasping.cloud import clean_cloud, complete_by_extrusion, masked_points
from handover_drake.grasping.shape_prior import fit_shape_prior
from handover_drake.messages import ParsedCommand
from handover_drake.models.catalog import load_catalog
from handover_drake.perception.detector import CatalogDetector
from handover_drake.perception.gaze import gaussian_heatmap
from handover_drake.perception.parts import fit_object_frame
from handover_drake.perception.segmentation import Instance, TablePlane, segment
from handover_drake.perception.selection import select_object
from handover_drake.person.scene_truth import camera_frame, objects_in_view
from handover_drake.scenario import ObjectPlacement
from handover_drake.settings import intrinsics

TABLE = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)


def top_view_points(cls_name: str, yaw: float, origin_xy, scale: float) -> np.ndarray:
    """What a camera straight above sees of the class template placed at a pose (one point per 4 mm cell)."""
    from handover_drake.perception.template_fit import surface_template

    template = surface_template(load_catalog().get(cls_name))
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    points = scale * template.points @ R.T + [origin_xy[0], origin_xy[1], 0.0]
    cells = np.floor(points[:, :2] / 0.004).astype(np.int64)
    order = np.lexsort((-points[:, 2], cells[:, 1], cells[:, 0]))
    _, first = np.unique(cells[order], axis=0, return_index=True)
    return points[order[first]]


def test_the_template_fit_recovers_a_mugs_yaw_position_and_scale_from_its_top_view():
    points = top_view_points("mug", 2.2, (0.41, -0.13), 1.03)
    instance = Instance(0, np.zeros((2, 2), bool), (0, 0, 1, 1), points, TABLE.height(points),
                        np.zeros((len(points), 3), np.uint8))
    fit = fit_object_frame(instance, TABLE, load_catalog().get("mug"))
    yaw = np.arctan2(fit.x_W[1], fit.x_W[0])
    assert abs(np.angle(np.exp(1j * (yaw - 2.2)))) < np.radians(4)       # the handle tells the yaw
    assert np.linalg.norm(fit.origin_W[:2] - [0.41, -0.13]) < 0.004
    assert abs(fit.scale - 1.03) < 0.02
    assert fit.error_m < 0.002


@pytest.fixture(scope="module")
def drill_scene(default_scenario):
    objects = [ObjectPlacement("power_drill", "black", 1.0, [-0.1, -0.05], 150.0),
               ObjectPlacement("mug", "red", 1.0, [-0.1, 0.14], 0.0)]
    scenario = dataclasses.replace(default_scenario, objects=objects).validate()
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    K = intrinsics(scenario)
    segmentation = segment(rgb, depth, K, X_WC)
    truth = {o.class_name: o for o in objects_in_view(station, labels)}
    placed = {o.class_name: o for o in station.objects}
    return dict(segmentation=segmentation, truth=truth, placed=placed, depth=depth, K=K, X_WC=X_WC)


def select(scene, name, part=None, holder=None):
    target = scene["truth"][name]
    heatmap = gaussian_heatmap(tuple(target.centroid), (640, 480))
    return select_object(scene["segmentation"], heatmap, ParsedCommand("", name.replace("_", " "), part, holder),
                         CatalogDetector())


def test_an_object_split_by_colour_is_joined_and_its_hidden_handle_located(drill_scene):
    truth = drill_scene["truth"]["power_drill"]
    selection = select(drill_scene, "power_drill", "handle", "human")
    iou = (selection.object_mask & truth.mask).sum() / (selection.object_mask | truth.mask).sum()
    assert iou > 0.9, (iou, selection.flags)
    precision = (selection.part_mask & truth.part_masks["handle"]).sum() / max(selection.part_mask.sum(), 1)
    assert selection.part_mask.sum() > 100 and precision > 0.8


def test_the_shape_prior_completes_the_handle_under_the_barrel_where_extrusion_invents_a_wall(drill_scene):
    scene = drill_scene
    selection = select(scene, "power_drill")
    points_W = scene["segmentation"].points_W
    table = scene["segmentation"].table
    prior = fit_shape_prior(selection.object_label, points_W, selection.object_mask, table)
    assert prior is not None and prior.fit_error_m < 0.005
    observed, normals = clean_cloud(masked_points(points_W, selection.object_mask), scene["X_WC"][:3, 3])
    surfaces = PartSurfaces.of(scene["placed"]["power_drill"])

    def off_surface_fraction(cloud):
        completed = cloud.points[~cloud.observed]
        distance = np.min(np.vstack(list(surfaces.distances(completed).values())), axis=0)
        return float(np.mean(distance > 0.01))

    by_prior = prior.complete(observed, normals, table)
    by_extrusion = complete_by_extrusion(observed, normals, table)
    print(f"completed points off the true surface: prior {off_surface_fraction(by_prior):.2f}, "
          f"extrusion {off_surface_fraction(by_extrusion):.2f}")
    assert off_surface_fraction(by_prior) < 0.1 < off_surface_fraction(by_extrusion)
    # The template labels the completed handle: most of the true handle has a labelled point within 1 cm.
    handle = by_prior.points[prior.on_part(by_prior.points, "handle")]
    true_handle = PartSurfaces.of(scene["placed"]["power_drill"]).trees["handle"].data
    assert np.mean(cKDTree(handle).query(true_handle)[0] < 0.01) > 0.8


def test_the_3d_judge_names_the_part_a_contact_touches(drill_scene):
    surfaces = PartSurfaces.of(drill_scene["placed"]["power_drill"])
    on_body = surfaces.trees["body"].data[:5]
    on_handle = surfaces.trees["handle"].data[:5]
    assert surfaces.grasp_on_part(on_body[:2], "body") and not surfaces.grasp_on_part(on_handle[:2], "body")
    assert surfaces.touched_parts(np.array([[5.0, 5.0, 5.0]])) == [None]          # in the air: no part
    assert not surfaces.part_left_free(np.vstack([on_body[:3], on_handle[:1]]), "handle")
    assert surfaces.part_left_free(on_body[:4] + [0.0, 0.0, 0.02], "handle")


def test_a_template_is_sampled_once_kept_in_the_cache_and_read_back_bit_for_bit(tmp_path, monkeypatch):
    import shutil

    import numpy as np

    from handover_drake.models.catalog import OBJECTS_DIR
    from handover_drake.perception import template_fit as tf

    monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "mug"
    shutil.copytree(OBJECTS_DIR / "mug", folder)
    parts = tuple(sorted(p.stem for p in folder.glob("*.obj") if "_" not in p.stem))
    tf._surface_template.cache_clear()
    first = tf._surface_template(str(folder), True, parts)
    kept = list((tmp_path / "cache" / "templates").glob("*.npz"))
    assert len(kept) == 1
    tf._surface_template.cache_clear()
    again = tf._surface_template(str(folder), True, parts)             # read from the cache
    sampled = tf._sample_template(str(folder), True, parts)
    for a, b, c in zip((first.points, first.normals, first.part_index), (again.points, again.normals,
                                                                         again.part_index), sampled):
        assert np.array_equal(a, b) and np.array_equal(a, c)
    mesh = folder / f"{parts[0]}.obj"
    mesh.write_text(mesh.read_text().replace("v ", "v  ", 1))           # the same shape, another file
    tf._surface_template.cache_clear()
    tf._surface_template(str(folder), True, parts)
    assert len(list((tmp_path / "cache" / "templates").glob("*.npz"))) == 2   # a changed mesh: a new key
    tf._surface_template.cache_clear()
