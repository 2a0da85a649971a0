"""User catalogs: a user's own meshes as object classes, checked, cached and built into the station."""

import numpy as np
import pytest
import trimesh
from pydrake.systems.analysis import Simulator
from trimesh.creation import box, cylinder, torus

from handover_drake.models.catalog import CatalogError, load_catalog
from handover_drake.models.user_catalog import catalog_with

CATALOG = """
classes:
  mallet:
    mesh: meshes/mallet.obj
    mass_kg: 0.4
    standard_part: handle
    synonyms: [wooden hammer]
    colours: {brown: {main: brown}}
    parts:
      head: {box_min: [0.089, -0.07, -0.01], box_max: [0.15, 0.07, 0.06]}
      handle: {box_min: [-0.14, -0.02, -0.01], box_max: [0.089, 0.02, 0.03]}
  spray_can:
    mesh: meshes/spray_can.ply
    colours: {red: {main: red, accent: white}}
    parts:
      cap: {box_min: [-0.03, -0.03, 0.171], box_max: [0.03, 0.03, 0.21], colour: accent}
  toy:
    mesh: meshes/toy.glb
    mass_kg: 0.1
    standard_part: handle
    parts:
      handle: {box_min: [-0.04, -0.01, 0.061], box_max: [0.04, 0.01, 0.13]}
  open_cup:
    mesh: meshes/open_cup.obj
    mass_kg: 0.05
  can_mm:
    mesh: meshes/can_mm.stl
    scale: 0.001
    robot_knows: false
"""


def _meshes(folder):
    folder.mkdir(parents=True, exist_ok=True)
    handle = cylinder(radius=0.012, height=0.22, sections=16,
                      transform=trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    handle.apply_translation([-0.02, 0, 0.012])
    head = box([0.05, 0.12, 0.05])
    head.apply_translation([0.115, 0, 0.025])
    trimesh.util.concatenate([handle, head]).export(folder / "mallet.obj")
    body = cylinder(radius=0.033, height=0.17, sections=24)
    body.apply_translation([0, 0, 0.085])
    cap = cylinder(radius=0.02, height=0.03, sections=24)
    cap.apply_translation([0, 0, 0.185])
    can = trimesh.util.concatenate([body, cap])
    can.export(folder / "spray_can.ply")
    can.apply_scale(1000.0)
    can.export(folder / "can_mm.stl")                       # millimetres: the catalog says scale 0.001
    block = box([0.08, 0.06, 0.06])
    block.apply_translation([0, 0, 0.03])
    loop = torus(0.025, 0.006, major_sections=24, minor_sections=8)
    loop.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    loop.apply_translation([0, 0, 0.0905])                 # standing on the block
    trimesh.util.concatenate([block, loop]).export(folder / "toy.glb")
    cup = cylinder(radius=0.035, height=0.09, sections=24)
    cup.apply_translation([0, 0, 0.045])
    top = cup.face_normals[:, 2] > 0.9                      # no lid: a hole no repair closes
    cup.update_faces(~top)
    cup.remove_unreferenced_vertices()
    cup.export(folder / "open_cup.obj")


@pytest.fixture(scope="module")
def catalog_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("user_catalog")
    _meshes(folder / "meshes")
    path = folder / "objects.yaml"
    path.write_text(CATALOG)
    return path


@pytest.fixture(autouse=True)
def _cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("HANDOVER_DRAKE_CACHE", str(tmp_path_factory.getbasetemp() / "cache"))


def _report(catalog_file, name):
    from handover_drake.models.user_catalog import read_catalog_file

    shipped = load_catalog()
    return next(r for r in read_catalog_file(catalog_file, shipped.named_colours, set(shipped.classes))[1]
                if r.name == name)


def test_a_user_catalog_adds_its_mesh_classes_after_the_shipped_ones(catalog_file):
    catalog = catalog_with((str(catalog_file),))
    shipped = load_catalog()
    assert set(catalog.classes) == set(shipped.classes) | {"mallet", "spray_can", "toy", "open_cup", "can_mm"}
    mallet = catalog.get("mallet")
    assert (mallet.mass_kg, mallet.standard_part, mallet.synonyms) == (0.4, "handle", ("wooden hammer",))
    assert list(mallet.parts) == ["head", "handle"]
    assert np.allclose(mallet.aabb_max - mallet.aabb_min, [0.27, 0.12, 0.05], atol=1e-3)
    assert mallet.aabb_min[2] == pytest.approx(0.0003, abs=1e-5)       # lifted onto its support feet
    # A faces' part is the first box holding its centroid; the rest is the body.
    assert list(catalog.get("spray_can").parts) == ["cap", "body"]
    assert catalog.get("spray_can").parts["cap"].aabb_min[2] == pytest.approx(0.1703, abs=1e-3)
    assert catalog.get("can_mm").robot_knows is False and mallet.robot_knows is True


def test_mass_and_inertia_come_from_the_mesh(catalog_file):
    can = catalog_with((str(catalog_file),)).get("spray_can")
    volume = np.pi * 0.033 ** 2 * 0.17 + np.pi * 0.02 ** 2 * 0.03      # the 24-sided prisms hold 1.1 % less
    assert can.volume_m3 == pytest.approx(volume, rel=0.02)
    assert can.mass_kg == pytest.approx(500.0 * can.volume_m3)             # no mass given: 500 kg/m^3
    assert np.allclose(can.com[:2], 0.0, atol=1e-6) and 0.085 < can.com[2] < 0.1
    # A solid cylinder's moment about its axis: m r^2 / 2 per unit mass (the cap adds a little less).
    assert can.inertia_unit_mass[2, 2] == pytest.approx(0.033 ** 2 / 2, rel=0.06)
    assert "mass_kg missing" in " ".join(_report(catalog_file, "spray_can").notes)
    millimetres = catalog_with((str(catalog_file),)).get("can_mm")
    assert np.allclose(millimetres.aabb_max - millimetres.aabb_min, can.aabb_max - can.aabb_min, atol=1e-5)


def test_a_mesh_with_a_hole_gets_its_mass_properties_from_its_convex_hull(catalog_file):
    report = _report(catalog_file, "open_cup")
    assert not report.watertight and "not watertight" in " ".join(report.notes)
    cup = catalog_with((str(catalog_file),)).get("open_cup")
    # Without a lid the mesh encloses nothing: the solid hull, a 24-sided prism (1.1 % under the cylinder).
    assert cup.volume_m3 == pytest.approx(np.pi * 0.035 ** 2 * 0.09, rel=0.02)
    assert cup.com[2] == pytest.approx(0.045 + 0.0003, abs=1e-4) and cup.mass_kg == 0.05
    assert report.parts["body"][1] >= 1


def test_a_handle_loop_is_decomposed_and_convex_parts_are_their_hulls(catalog_file):
    pieces = {name: _report(catalog_file, name).parts for name in ("mallet", "toy")}
    assert pieces["mallet"]["head"][1] == 1 and pieces["mallet"]["handle"][1] == 1
    assert pieces["toy"]["body"][1] == 1 and pieces["toy"]["handle"][1] >= 4      # a loop is not one hull


def test_a_class_is_processed_once_and_then_read_from_the_cache(catalog_file):
    first = _report(catalog_file, "toy")
    again = _report(catalog_file, "toy")
    assert again.cached and again.seconds == 0.0
    assert again.parts == first.parts and again.volume_m3 == first.volume_m3


@pytest.mark.parametrize("spec, error", [
    ("mesh: meshes/nowhere.obj", "mallet': mesh: file not found"),
    ("mesh: meshes/garbage.obj", "mallet': mesh: garbage.obj: "),
    ("mesh: meshes/flat.obj", "mallet': mesh: flat.obj: zero volume"),
    ("mesh: meshes/mallet.obj\n    parts: {head: {box_min: [0, 0, 0], box_max: [0.1, 0, 0.1]}}",
     "mallet': parts.head: empty part box"),
    ("mesh: meshes/mallet.obj\n    parts: {head: {box_min: [1, 1, 1], box_max: [2, 2, 2]}}",
     "mallet': parts.head: the box holds none of the mesh's faces"),
    ("mesh: meshes/mallet.obj\n    colours: {pink: {main: pink}}", "mallet': colours.pink.main: unknown colour 'pink'"),
    ("mesh: meshes/mallet.obj\n    standard_part: blade", "mallet': standard_part: 'blade' is not among the parts"),
    ("mesh: meshes/mallet.obj\n    scale: 100", "mallet': scale: the object is 27 m across"),
    ("shape: box", "mallet': shape: unknown field"),
])
def test_a_bad_class_is_an_error_naming_the_class_and_field(catalog_file, tmp_path, spec, error):
    (tmp_path / "meshes").mkdir()
    for name in ("mallet.obj",):
        (tmp_path / "meshes" / name).write_bytes((catalog_file.parent / "meshes" / name).read_bytes())
    (tmp_path / "meshes" / "garbage.obj").write_text("this is not a mesh\n")
    square = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]], [[0, 1, 2], [0, 2, 3]])
    square.export(tmp_path / "meshes" / "flat.obj")
    path = tmp_path / "bad.yaml"
    path.write_text(f"classes:\n  mallet:\n    {spec}\n")
    with pytest.raises(CatalogError, match="^" + str(path).replace(".", r"\.") + ": class '" + error.replace("(", r"\(")):
        catalog_with((str(path),))


def test_a_class_name_defined_twice_is_an_error_naming_the_file(tmp_path, catalog_file):
    from handover_drake.scenario import ScenarioError, load_scenario

    path = tmp_path / "clash.yaml"
    path.write_text(f"classes:\n  mug:\n    mesh: {catalog_file.parent / 'meshes' / 'toy.glb'}\n")
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("catalogs: [clash.yaml]\n")
    with pytest.raises(ScenarioError, match=f"{path}: class 'mug' is already defined"):
        load_scenario(scenario)


def test_a_scenario_places_user_classes_from_a_catalog_beside_it(catalog_file):
    from handover_drake.scenario import load_scenario
    from handover_drake.station import build_holding_diagram

    scenario = catalog_file.parent / "scenario.yaml"
    scenario.write_text("catalogs: [objects.yaml]\nobjects:\n"
                        "  - {class_name: mallet, xy: [0.0, 0.15]}\n"
                        "  - {class_name: toy, xy: [0.1, -0.1]}\n"
                        "  - {class_name: can_mm, xy: [-0.12, -0.08]}\n"
                        "  - {class_name: mug, xy: [0.0, -0.05], yaw_deg: 90}\n")
    loaded = load_scenario(scenario)
    assert loaded.catalogs == [str(catalog_file)]
    diagram, station = build_holding_diagram(loaded)
    plant = station.plant
    bodies = [plant.GetBodyByName("body", plant.GetModelInstanceByName(o.name)) for o in station.objects]
    assert [round(b.default_mass(), 4) for b in bodies[:2]] == [0.4, 0.1]
    simulator = Simulator(diagram)
    simulator.Initialize()
    context = plant.GetMyContextFromRoot(simulator.get_context())
    before = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in bodies])
    simulator.AdvanceTo(2.0)
    after = np.array([plant.EvalBodyPoseInWorld(context, b).translation() for b in bodies])
    assert 1000 * np.linalg.norm(after - before, axis=1).max() < 1.0          # every object rests still
    labels = set(station.label_names.values())
    assert {"obj0_mallet/head", "obj0_mallet/handle", "obj1_toy/handle", "obj1_toy/body"} <= labels


def test_catalog_check_prints_each_class_and_fails_clearly_on_a_bad_one(catalog_file, tmp_path, capsys):
    from handover_drake.cli import main

    assert main(["catalog", "check", str(catalog_file)]) == 0
    out = capsys.readouterr().out
    assert "mallet: 27.0 x 12.0 x 5.0 cm, 0.400 kg" in out and "unknown to the robot" in out
    assert "5 classes ok" in out
    bad = tmp_path / "bad.yaml"
    bad.write_text("classes:\n  lamp:\n    mesh: lamp.obj\n")
    assert main(["catalog", "check", str(bad)]) == 2
    assert f"error: {bad}: class 'lamp': mesh: file not found" in capsys.readouterr().err


def test_a_mesh_class_template_keeps_its_whole_surface_the_inside_of_a_handle_loop_too(catalog_file):
    # The template (parts of the world's judge, and of the robot's knowledge of a registered class) samples
    # the user's own surface: the V-HACD pieces of a loop are hulls, which hold its inner side.
    from handover_drake.perception.template_fit import surface_template

    toy = catalog_with((str(catalog_file),)).get("toy")
    template = surface_template(toy)
    handle = template.points[template.part_index == template.parts.index("handle")]
    lift = toy.aabb_min[2] - 0.0                       # the mesh was lifted onto its feet
    radial = np.hypot(handle[:, 0], handle[:, 2] - (0.0905 + lift))      # about the loop's axis (y)
    assert np.min(radial) < 0.025 - 0.005 and np.max(radial) > 0.025 + 0.005
    assert len(template.parts) == 2 and np.all(np.isin(template.part_index, [0, 1]))


def test_the_robot_learns_a_registered_class_from_its_mesh_and_not_one_it_is_not_to_know(catalog_file):
    # Registering is all it takes: the detector's descriptors from renders of the mesh, its name and synonyms,
    # its parts by the template, its shape prior. A class with robot_knows: false stays unknown.
    from handover_drake.grasping.shape_prior import fit_shape_prior
    from handover_drake.models.learning import robot_detector
    from handover_drake.perception.parts import locate_part
    from handover_drake.perception.segmentation import segment
    from handover_drake.person.scene_truth import camera_frame, objects_in_view
    from handover_drake.scenario import load_scenario, robot_catalog
    from handover_drake.settings import intrinsics

    folder = catalog_file.parent
    (folder / "two.yaml").write_text(
        "classes:\n"
        "  toy:\n    mesh: meshes/toy.glb\n    mass_kg: 0.1\n    standard_part: handle\n"
        "    synonyms: [toy box]\n    colours: {green: {main: green}, red: {main: red}}\n"
        "    parts:\n      handle: {box_min: [-0.04, -0.01, 0.061], box_max: [0.04, 0.01, 0.13]}\n"
        "  can_mm:\n    mesh: meshes/can_mm.stl\n    scale: 0.001\n    robot_knows: false\n")
    (folder / "two_scenario.yaml").write_text(
        "catalogs: [two.yaml]\nobjects:\n  - {class_name: toy, colour: red, xy: [0.05, 0.0], yaw_deg: 20}\n"
        "  - {class_name: can_mm, xy: [-0.12, -0.1]}\n  - {class_name: mug, xy: [0.12, 0.12], yaw_deg: 90}\n")
    scenario = load_scenario(folder / "two_scenario.yaml")
    assert set(robot_catalog(scenario).classes) == set(load_catalog().classes) | {"toy"}
    detector = robot_detector(scenario)
    assert detector.knows("toy") and detector.knows("toy box") and not detector.knows("can mm")
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    segmentation = segment(rgb, depth, intrinsics(scenario), X_WC)
    truth = {o.class_name: o for o in objects_in_view(station, labels)}
    found = detector.detect(segmentation, "toy")
    toy = segmentation.instances[found[0].instance]
    assert found[0].label == "toy" and (toy.mask & truth["toy"].mask).sum() > 0.8 * truth["toy"].mask.sum()
    region = locate_part(toy, segmentation.table, "toy", "handle", catalog=detector.catalog)
    handle = truth["toy"].part_masks["handle"]
    assert region.method == "template" and (region.mask & handle).sum() > 0.5 * handle.sum()
    prior = fit_shape_prior("toy", segmentation.points_W, toy.mask, segmentation.table, catalog=detector.catalog)
    assert prior is not None and set(prior.parts) == {"handle", "body"}
    # "Give me that one" with gaze on the can the robot does not know: like none of its classes (open set),
    # so no class and no template; with gaze on the mug, the mug.
    from handover_drake.messages import ParsedCommand
    from handover_drake.perception.gaze import gaussian_heatmap
    from handover_drake.perception.selection import select_object

    descriptions = detector.describe(segmentation)
    limit = detector._classifier.novelty_limit
    assert 0.5 < limit < 2.0
    that_one = ParsedCommand("Give me that one.", None)
    chosen = {}
    for name in ("can_mm", "mug"):
        selection = select_object(segmentation, gaussian_heatmap(tuple(truth[name].centroid), (640, 480)),
                                  that_one, detector, descriptions)
        assert selection.ok and (selection.object_mask & truth[name].mask).sum() > 0.8 * truth[name].mask.sum()
        chosen[name] = selection
    can = descriptions[chosen["can_mm"].object_instance]
    mug = descriptions[chosen["mug"].object_instance]
    assert can["novel"] and can["nearest"] > limit and not mug["novel"] and mug["nearest"] < limit
    assert chosen["can_mm"].object_label is None
    assert "the chosen object is like none the robot knows: no class, no template" in chosen["can_mm"].flags
    assert chosen["mug"].object_label == "mug" and chosen["mug"].shape_class is None
    # "The wooden hammer" (a known word, no hammer in view) with gaze on the can: the object looked at, like none
    # the robot knows, said so; with gaze on the mug, nothing (a known object is never taken for it).
    hammer = ParsedCommand("Give me the wooden hammer.", "wooden hammer")
    on_can = select_object(segmentation, gaussian_heatmap(tuple(truth["can_mm"].centroid), (640, 480)), hammer,
                           detector, descriptions)
    assert on_can.ok and on_can.object_instance == chosen["can_mm"].object_instance and on_can.object_label is None
    assert "no 'wooden hammer' in view: chose the object looked at, like none the robot knows" in on_can.flags
    on_mug = select_object(segmentation, gaussian_heatmap(tuple(truth["mug"].centroid), (640, 480)), hammer,
                           detector, descriptions)
    assert not on_mug.ok and on_mug.reason == "no 'wooden hammer' in view"
    flat = np.full((480, 640), 1.0 / (480 * 640))
    blind = select_object(segmentation, flat, hammer, detector, descriptions)
    assert not blind.ok and blind.reason == "no 'wooden hammer' in view"
    # Unnamed, it may still be completed by a known shape that fits it: said in a flag, one part only.
    shape = chosen["can_mm"].shape_class
    assert (shape is not None) == any(f.startswith("completed by the shape of the known") for f in chosen["can_mm"].flags)
    if shape is not None:
        can_prior = fit_shape_prior(shape, segmentation.points_W, chosen["can_mm"].object_mask, segmentation.table,
                                    chosen["can_mm"].object_fit, detector.catalog, shape_only=True)
        assert can_prior is not None and can_prior.parts == ("body",) and not can_prior.part_index.any()


def test_a_user_mesh_known_by_name_and_one_unknown_asked_for_as_that_one_are_handed_over(catalog_file, tmp_path):
    # The novel-objects protocol, two episodes: the toy (known; asked for by its synonym, "the toy box")
    # and the millimetre can (unknown to the robot; "Give me that one.", chosen by gaze), each among five
    # shipped objects, whole handovers judged as in e2e.
    import json

    from handover_drake.evaluation.novel_protocol import run_novel_protocol

    two = catalog_file.parent / "two.yaml"
    if not two.exists():
        test_the_robot_learns_a_registered_class_from_its_mesh_and_not_one_it_is_not_to_know(catalog_file)
    report, results = run_novel_protocol(tmp_path, str(two), scenes=2, seed=1, progress=False)
    by_class = {r["spec"]["class"]: r for r in results}
    assert by_class["toy"]["request"]["command"] == "Hand me the toy box, I want to hold the handle."
    assert by_class["can_mm"]["request"]["command"] == "Give me that one."
    for name, result in by_class.items():
        assert result["success"], (name, result["outcome"])
        assert result["selected_correct"]
    assert by_class["toy"]["part_left_free"] is True and by_class["toy"]["selected"] == "toy"
    # "that one": gaze alone; the can is like no class the robot knows, so it has none
    assert by_class["can_mm"]["selected"] is None
    assert (report["success_rate"], report["selected_rate"], report["part_left_free_rate"]) == (1.0, 1.0, 1.0)
    assert set(json.loads(json.dumps(report))["per_class"]) == {"toy", "can_mm"}


def test_catalog_show_renders_each_class_with_its_parts(catalog_file, tmp_path, capsys):
    import cv2

    from handover_drake.cli import main

    assert main(["catalog", "show", str(catalog_file), "--out", str(tmp_path)]) == 0
    for name in ("mallet", "spray_can", "toy", "open_cup", "can_mm"):
        image = cv2.imread(str(tmp_path / f"{name}.png"))
        assert image is not None and image.shape[0] > 300 and image.std() > 10, name   # a picture, not blank
    assert "toy: " in capsys.readouterr().out
