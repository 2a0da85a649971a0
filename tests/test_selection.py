"""Segmentation, the text-to-box detector, parts, Algorithm 1 and the ObjectSelector system."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from handover_drake.messages import ParsedCommand
from handover_drake.models.catalog import load_catalog
from handover_drake.perception.detector import CatalogDetector
from handover_drake.perception.gaze import gaussian_heatmap
from handover_drake.perception.parts import locate_part
from handover_drake.perception.segmentation import segment
from handover_drake.perception.selection import select_object
from handover_drake.person.scene_truth import camera_frame, objects_in_view
from handover_drake.scenario import ObjectPlacement, SceneRandomizerConfig
from handover_drake.settings import intrinsics

CLASSES = sorted(load_catalog().classes)
GROUPS = [CLASSES[0:9], CLASSES[9:17], CLASSES[17:25]]


def iou(a, b):
    return (a & b).sum() / max((a | b).sum(), 1)


class View:
    """One rendered scene: the frame, its segmentation and its ground truth."""

    def __init__(self, scenario):
        self.scenario = scenario
        rgb, depth, labels, X_WC, station = camera_frame(scenario)
        self.rgb, self.depth, self.X_WC = rgb, depth, X_WC
        self.segmentation = segment(rgb, depth, intrinsics(scenario), X_WC)
        self.truth = objects_in_view(station, labels)

    def instance_of(self, obj):
        return max(self.segmentation.instances, key=lambda i: iou(i.mask, obj.mask))


@pytest.fixture(scope="module")
def detector():
    return CatalogDetector()


@pytest.fixture(scope="module")
def group_views(default_scenario):
    views = []
    for k, group in enumerate(GROUPS):
        scene = SceneRandomizerConfig(seed=40 + k, count=len(group), classes=group)
        views.append(View(dataclasses.replace(default_scenario, scene=scene, objects=[])))
    return views


@pytest.fixture(scope="module")
def two_mugs(default_scenario):
    objects = [ObjectPlacement("mug", "red", 1.0, [-0.12, 0.05], 0.0), ObjectPlacement("mug", "blue", 1.0, [0.1, 0.05], 180.0),
               ObjectPlacement("knife", "black", 1.0, [0.05, -0.21], 0.0),
               ObjectPlacement("cup", "yellow", 1.0, [-0.12, -0.12], 0.0),
               ObjectPlacement("cup", "blue", 1.0, [-0.0435, -0.12], 0.0)]   # rims touching the yellow cup
    return View(dataclasses.replace(default_scenario, objects=objects).validate())


def test_segmentation_finds_every_object_with_accurate_masks(group_views):
    ious = []
    for view in group_views:
        assert len(view.truth) <= len(view.segmentation.instances) <= len(view.truth) + 4
        ious += [max(iou(i.mask, o.mask) for i in view.segmentation.instances) for o in view.truth]
    print(f"mask IoU over {len(ious)} objects: median {np.median(ious):.3f}, >= 0.7: {np.mean(np.array(ious) >= 0.7):.0%}")
    assert np.median(ious) >= 0.9 and np.mean(np.array(ious) >= 0.7) >= 0.8


def test_the_table_plane_is_the_least_squares_plane_of_its_inliers():
    """A tilted table with objects on it: the fit is the exact least-squares plane of the points within
    2 mm of it (whatever RANSAC's threads drew first), so the same points give the same plane."""
    from handover_drake.perception.segmentation import TABLE_DISTANCE_M, fit_table_plane, least_squares_plane
    rng = np.random.default_rng(3)
    normal = np.array([0.02, -0.01, 1.0]) / np.linalg.norm([0.02, -0.01, 1.0])
    xy = rng.uniform(-0.25, 0.25, (6000, 2))
    table = np.column_stack([xy, -(xy @ normal[:2] + 0.001) / normal[2]]) + rng.normal(0, 0.0003, (6000, 1)) * normal
    objects = np.column_stack([rng.uniform(-0.05, 0.05, (2000, 2)), rng.uniform(0.01, 0.1, 2000)])
    points = np.vstack([table, objects])
    plane = fit_table_plane(points, np.array([0.0, 0.0, 0.6]))
    inliers = points[np.abs(points @ plane.normal + plane.offset) <= TABLE_DISTANCE_M]
    expected_normal, expected_offset = least_squares_plane(inliers)
    sign = np.sign(expected_normal @ plane.normal)
    assert np.array_equal(sign * expected_normal, plane.normal) and sign * expected_offset == plane.offset
    assert plane.normal @ normal > 1 - 1e-6 and abs(plane.offset - 0.001) < 1e-4 and len(inliers) >= 5900
    again = fit_table_plane(points, np.array([0.0, 0.0, 0.6]))
    assert np.array_equal(again.normal, plane.normal) and again.offset == plane.offset


def test_touching_objects_come_apart_by_colour(two_mugs):
    cans = [o for o in two_mugs.truth if o.class_name == "cup"]
    assert len(cans) == 2
    for can in cans:
        assert iou(two_mugs.instance_of(can).mask, can.mask) > 0.8
    assert two_mugs.instance_of(cans[0]).index != two_mugs.instance_of(cans[1]).index


def unique_synonym(name):
    catalog = load_catalog()
    others = {s for c in catalog.classes.values() if c.name != name for s in c.synonyms} | set(catalog.classes)
    return next((s for s in catalog.get(name).synonyms if s not in others and s.replace(" ", "_") not in others), None)


def test_the_detector_finds_each_class_by_name_and_by_a_synonym(group_views, detector):
    missed = []
    for view in group_views:
        for obj in view.truth:
            for query in filter(None, (obj.class_name.replace("_", " "), unique_synonym(obj.class_name))):
                found = detector.detect(view.segmentation, query)
                if not found or iou(view.segmentation.instances[found[0].instance].mask, obj.mask) < 0.5:
                    missed.append(f"{obj.class_name} as {query!r}")
    print(f"missed {len(missed)} of {2 * sum(len(v.truth) for v in group_views)}: {missed}")
    assert len(missed) <= 2, missed


def test_colour_words_pick_the_right_copy(two_mugs, detector):
    for colour in ("red", "blue"):
        best = detector.detect(two_mugs.segmentation, f"{colour} mug")[0]
        mug = next(o for o in two_mugs.truth if o.class_name == "mug" and o.colour == colour)
        assert iou(two_mugs.segmentation.instances[best.instance].mask, mug.mask) > 0.8


@pytest.mark.parametrize("query", ["teapot", "wrench", "banana", "blorf"])
def test_an_absent_object_gives_no_detection(two_mugs, detector, query):
    assert detector.detect(two_mugs.segmentation, query) == []


def test_parts_for_each_part_bearing_class(group_views):
    scores = {}
    for view in group_views:
        for obj in view.truth:
            instance = view.instance_of(obj)
            for part, truth_mask in obj.part_masks.items():
                region = locate_part(instance, view.segmentation.table, obj.class_name, part)
                if truth_mask.sum() < 40:            # hardly visible from above
                    continue
                scores[f"{obj.class_name}/{part}"] = 0.0 if region.mask is None else iou(region.mask, truth_mask)
    print({k: round(v, 2) for k, v in sorted(scores.items())})
    assert np.median(list(scores.values())) >= 0.6
    assert scores["mug/handle"] >= 0.4 and scores["knife/blade"] >= 0.5 and scores["hammer/head"] >= 0.5


def test_a_part_the_object_lacks_is_a_defined_outcome(two_mugs):
    knife = next(o for o in two_mugs.truth if o.class_name == "knife")
    region = locate_part(two_mugs.instance_of(knife), two_mugs.segmentation.table, "knife", "trigger")
    assert region.mask is None and region.method == "absent" and "has no 'trigger'" in region.reason


def test_an_unknown_objects_handle_is_its_thin_end_and_a_can_has_none(default_scenario):
    # Parts of an object no template knows, by its shape seen from above: the thin run at one end of its
    # length is "the handle", the rest "the body". Shipped objects stand in for unknown ones (no class given).
    objects = [ObjectPlacement("mug", "red", 1.0, [-0.12, 0.05], 0.0),
               ObjectPlacement("hammer", "wooden", 1.0, [0.05, -0.12], 30.0),
               ObjectPlacement("spatula", "black", 1.0, [0.13, 0.05], -60.0),
               ObjectPlacement("chef_can", "", 1.0, [-0.12, -0.12], 0.0)]
    view = View(dataclasses.replace(default_scenario, objects=objects).validate())
    for obj in view.truth:
        instance = view.instance_of(obj)
        handle = locate_part(instance, view.segmentation.table, None, "grip")
        if obj.class_name == "chef_can":
            assert handle.mask is None and "no end of it narrows" in handle.reason
            lid = locate_part(instance, view.segmentation.table, None, "lid")     # its lid is its top
            table = view.segmentation.table
            assert lid.method == "geometry" and lid.part == "top"
            assert table.height(lid.points_W).min() >= np.percentile(instance.heights, 75) - 1e-6
            continue
        truth = obj.part_masks["handle"]
        assert handle.method == "shape" and (handle.mask & truth).sum() > 0.85 * truth.sum(), obj.class_name
        assert (handle.mask & truth).sum() > 0.95 * handle.mask.sum(), obj.class_name
        body = locate_part(instance, view.segmentation.table, None, "body")
        assert not (body.mask & handle.mask).any() and (body.mask | handle.mask).sum() == instance.mask.sum()


def heatmap_on(obj):
    return gaussian_heatmap(tuple(obj.centroid), (640, 480))


def test_algorithm_1_gaze_picks_among_the_named_candidates(two_mugs, detector):
    blue = next(o for o in two_mugs.truth if o.class_name == "mug" and o.colour == "blue")
    selection = select_object(two_mugs.segmentation, heatmap_on(blue), ParsedCommand("mug", "mug"), detector)
    assert selection.ok and iou(selection.object_mask, blue.mask) > 0.8
    assert len(selection.candidates) == 2 and selection.used_gaze and selection.used_words
    gaze_only = select_object(two_mugs.segmentation, heatmap_on(blue), ParsedCommand("that one", None), detector)
    assert iou(gaze_only.object_mask, blue.mask) > 0.8 and "gaze alone" in gaze_only.flags[0]


def test_algorithm_1_holder_robot_gets_the_part_and_human_the_rest(two_mugs, detector):
    red = next(o for o in two_mugs.truth if o.class_name == "mug" and o.colour == "red")
    heatmap = heatmap_on(red)
    robot = select_object(two_mugs.segmentation, heatmap, ParsedCommand("t", "mug", "handle", "robot"), detector)
    human = select_object(two_mugs.segmentation, heatmap, ParsedCommand("t", "mug", "handle", "human"), detector)
    handle = red.part_masks["handle"]
    assert robot.allowed_mask.sum() < 0.4 * robot.object_mask.sum()
    assert iou(robot.allowed_mask, handle) > 0.5
    assert not (human.allowed_mask & robot.allowed_mask).any()
    assert (human.allowed_mask | robot.allowed_mask).sum() == human.object_mask.sum()
    assert robot.allowed_box is not None and human.allowed_box is not None


def test_algorithm_1_without_gaze_uses_words_and_says_so(two_mugs, detector):
    flat = np.full((480, 640), 1.0 / (480 * 640))
    selection = select_object(two_mugs.segmentation, flat, ParsedCommand("red mug", "red mug"), detector)
    red = next(o for o in two_mugs.truth if o.class_name == "mug" and o.colour == "red")
    assert selection.ok and iou(selection.object_mask, red.mask) > 0.8
    assert "heatmap flat: words alone" in selection.flags
    missing = select_object(two_mugs.segmentation, flat, ParsedCommand("teapot", "teapot"), detector)
    assert not missing.ok and "teapot" in missing.reason


def test_a_word_no_known_class_answers_to_is_chosen_by_gaze_and_says_so(two_mugs, detector):
    knife = next(o for o in two_mugs.truth if o.class_name == "knife")
    assert not detector.knows("duck") and detector.knows("mug") and detector.knows("red")
    duck = select_object(two_mugs.segmentation, heatmap_on(knife), ParsedCommand("the duck", "duck"), detector)
    assert duck.ok and iou(duck.object_mask, knife.mask) > 0.8
    assert duck.object_label is None                                   # its class stays unknown
    assert "no known object is called 'duck': chose by gaze" in duck.flags
    assert duck.reason.endswith("no known object is called 'duck': chose by gaze")
    # Its colour words still filter: gaze on the blue cup, "the yellow duck" is the yellow cup beside it.
    blue, yellow = (next(o for o in two_mugs.truth if o.class_name == "cup" and o.colour == c) for c in ("blue", "yellow"))
    chosen = select_object(two_mugs.segmentation, heatmap_on(blue), ParsedCommand("t", "yellow duck"), detector)
    assert chosen.ok and iou(chosen.object_mask, yellow.mask) > 0.8
    flat = np.full((480, 640), 1.0 / (480 * 640))
    blind = select_object(two_mugs.segmentation, flat, ParsedCommand("the duck", "duck"), detector)
    assert not blind.ok and blind.reason == "no known object is called 'duck' and no gaze to choose by"
    absent = select_object(two_mugs.segmentation, heatmap_on(knife), ParsedCommand("t", "banana"), detector)
    assert not absent.ok and absent.reason == "no 'banana' in view"   # a known class that is not there


def test_a_look_after_a_failed_try_takes_what_lies_where_the_last_look_had_the_object(two_mugs, detector):
    # Tuning e2e 70023/0: three blocked approaches pushed the spray bottle over onto its neighbours and the second
    # look recognised no spray bottle ("no 'spray bottle' in view"). A look after a failed try remembers where
    # the last one had the object: gaze chooses among what lies there, under the class seen before.
    from handover_drake.perception.selection import LastSeen
    knife = next(o for o in two_mugs.truth if o.class_name == "knife")
    segmentation = two_mugs.segmentation
    seen_at = LastSeen(segmentation.points_W[knife.mask & np.all(np.isfinite(segmentation.points_W), axis=-1)],
                       "screwdriver")
    command = ParsedCommand("Hand me the screwdriver.", "screwdriver")
    assert not select_object(segmentation, heatmap_on(knife), command, detector).ok      # none in view
    again = select_object(segmentation, heatmap_on(knife), command, detector, last_seen=seen_at)
    assert again.ok and iou(again.object_mask, knife.mask) > 0.8 and again.object_label == "screwdriver"
    assert any(flag.startswith("no 'screwdriver' recognised on this look") for flag in again.flags)
    # Nothing where it was (1 m away): as before, none in view.
    far = LastSeen(seen_at.points_W + np.array([1.0, 0.0, 0.0]), "screwdriver")
    gone = select_object(segmentation, heatmap_on(knife), command, detector, last_seen=far)
    assert not gone.ok and gone.reason == "no 'screwdriver' in view"
    # A class the detector does find is found as always, whatever was seen before.
    mug = select_object(segmentation, heatmap_on(knife), ParsedCommand("t", "mug"), detector, last_seen=seen_at)
    assert mug.ok and mug.object_label == "mug"


def test_object_selector_system_latches_one_result_per_command(two_mugs, detector):
    from pydrake.math import RigidTransform
    from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

    from handover_drake.systems.object_selector import ObjectSelector
    calls = []

    class Counting(CatalogDetector):
        def __init__(self):
            self.__dict__.update(detector.__dict__)

        def describe(self, segmentation):
            calls.append(1)
            return super().describe(segmentation)

    system = ObjectSelector(intrinsics(two_mugs.scenario), Counting())
    context = system.CreateDefaultContext()
    rgb = ImageRgba8U(640, 480)
    rgb.mutable_data[:, :, :3] = two_mugs.rgb
    depth = ImageDepth32F(640, 480)
    depth.mutable_data[:, :, 0] = two_mugs.depth
    blue = next(o for o in two_mugs.truth if o.class_name == "mug" and o.colour == "blue")
    system.GetInputPort("rgb_image").FixValue(context, rgb)
    system.GetInputPort("depth_image").FixValue(context, depth)
    system.GetInputPort("heatmap").FixValue(context, heatmap_on(blue))
    system.GetInputPort("X_WC").FixValue(context, RigidTransform(two_mugs.X_WC))
    system.GetInputPort("command").FixValue(context, ParsedCommand("", None))
    system.GetInputPort("attempt").FixValue(context, [0.0])
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.25)
    assert not system.GetOutputPort("selection").Eval(context).ok and calls == []
    system.GetInputPort("command").FixValue(context, ParsedCommand("give me the mug", "mug"))
    simulator.AdvanceTo(0.6)
    selection = system.GetOutputPort("selection").Eval(context)
    assert selection.ok and iou(selection.object_mask, blue.mask) > 0.8
    assert calls == [1]                                  # computed once, then latched
    # The supervisor's next try: one fresh look, tagged with it; the first look stays latched beside it.
    system.GetInputPort("attempt").FixValue(context, [1.0])
    simulator.AdvanceTo(1.0)
    again = system.GetOutputPort("selection").Eval(context)
    assert calls == [1, 1] and again.attempt == 1 and iou(again.object_mask, blue.mask) > 0.8
    assert system.first_selection(context).attempt == 0


def test_the_selector_keeps_the_object_it_saw_when_the_next_look_does_not_recognise_it(two_mugs, detector):
    # Through the system's ports: the first look finds the blue mug; on the supervisor's next try the detector
    # recognises no mug (as after a try that knocked it over). The selector remembers where it had it.
    from pydrake.math import RigidTransform
    from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

    from handover_drake.systems.object_selector import ObjectSelector

    class Forgetful(CatalogDetector):
        looks = 0

        def __init__(self):
            self.__dict__.update(detector.__dict__)

        def describe(self, segmentation):
            Forgetful.looks += 1
            return super().describe(segmentation)

        def detect(self, segmentation, query, descriptions=None):
            return [] if Forgetful.looks > 1 else super().detect(segmentation, query, descriptions)

    system = ObjectSelector(intrinsics(two_mugs.scenario), Forgetful())
    context = system.CreateDefaultContext()
    rgb, depth = ImageRgba8U(640, 480), ImageDepth32F(640, 480)
    rgb.mutable_data[:, :, :3] = two_mugs.rgb
    depth.mutable_data[:, :, 0] = two_mugs.depth
    blue = next(o for o in two_mugs.truth if o.class_name == "mug" and o.colour == "blue")
    for name, value in (("rgb_image", rgb), ("depth_image", depth), ("heatmap", heatmap_on(blue)),
                        ("X_WC", RigidTransform(two_mugs.X_WC)), ("command", ParsedCommand("give me the mug", "mug")),
                        ("attempt", [0.0])):
        system.GetInputPort(name).FixValue(context, value)
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.25)
    assert system.GetOutputPort("selection").Eval(context).ok
    system.GetInputPort("attempt").FixValue(context, [1.0])
    simulator.AdvanceTo(0.6)
    again = system.GetOutputPort("selection").Eval(context)
    assert again.ok and again.attempt == 1 and again.object_label == "mug" and iou(again.object_mask, blue.mask) > 0.8
    assert any(flag.startswith("no 'mug' recognised on this look") for flag in again.flags)
    # A new request starts afresh: nothing remembered, so the forgetful detector's "no mug" stands.
    system.GetInputPort("command").FixValue(context, ParsedCommand("the mug please", "mug"))
    system.GetInputPort("attempt").FixValue(context, [0.0])
    simulator.AdvanceTo(1.0)
    fresh = system.GetOutputPort("selection").Eval(context)
    assert not fresh.ok and fresh.reason == "no 'mug' in view"


def test_open_vocabulary_backend_runs_a_tiny_random_owlvit_from_a_folder(two_mugs, tmp_path):
    import torch
    from tokenizers import Tokenizer, models, pre_tokenizers, trainers
    from transformers import OwlViTConfig, OwlViTForObjectDetection, PreTrainedTokenizerFast
    from transformers.models.owlvit.image_processing_owlvit import OwlViTImageProcessor

    from handover_drake.perception.open_vocabulary import OpenVocabularyDetector
    torch.manual_seed(0)
    tokenizer = Tokenizer(models.WordLevel(unk_token="<unk>"))
    tokenizer.pre_tokenizer = pre_tokenizers.Whitespace()
    tokenizer.train_from_iterator(["a red mug", "the blue cup", "a knife"], trainers.WordLevelTrainer(
        special_tokens=["<pad>", "<unk>", "<s>", "</s>"]))       # OwlViT treats token id 0 as padding
    PreTrainedTokenizerFast(tokenizer_object=tokenizer, pad_token="<pad>", unk_token="<unk>", bos_token="<s>",
                            eos_token="</s>").save_pretrained(tmp_path)
    config = OwlViTConfig(
        text_config=dict(vocab_size=16, hidden_size=16, intermediate_size=32, num_hidden_layers=1,
                         num_attention_heads=2, max_position_embeddings=16, pad_token_id=0, bos_token_id=2,
                         eos_token_id=3),
        vision_config=dict(image_size=64, patch_size=16, hidden_size=16, intermediate_size=32, num_hidden_layers=1,
                           num_attention_heads=2), projection_dim=16)
    OwlViTForObjectDetection(config).save_pretrained(tmp_path)
    OwlViTImageProcessor(size={"height": 64, "width": 64}, crop_size={"height": 64, "width": 64}).save_pretrained(tmp_path)
    detector = OpenVocabularyDetector(str(tmp_path), threshold=0.0, min_iou=0.0)
    boxes = detector.boxes(two_mugs.rgb, "red mug")
    assert len(boxes) == 16 and all(0.0 <= score <= 1.0 for _, score in boxes)   # one per image patch
    detections = detector.detect(two_mugs.segmentation, "red mug")
    assert detections and all(d.instance < len(two_mugs.segmentation.instances) for d in detections)
    selection = select_object(two_mugs.segmentation, None, ParsedCommand("red mug", "red mug"), detector)
    assert selection.ok and "words alone" in selection.flags[0]
    with pytest.raises(RuntimeError, match="not found"):
        OpenVocabularyDetector(str(tmp_path / "missing"))


def test_an_unknown_objects_handle_between_two_bulks_is_its_neck():
    # A drill lying on its side seen from above: a barrel and a battery joined by a handle, no end of it thin.
    # Its height field on a 2 mm grid stands in for the camera's points (an object no template knows).
    from handover_drake.perception.segmentation import Instance, TablePlane, mask_box

    cell = 0.002
    v, u = np.mgrid[0:120, 0:120]
    x, y = (u - 60) * cell, (v - 60) * cell
    barrel = (np.abs(x) <= 0.09) & (np.abs(y - 0.07) <= 0.0225)
    battery = (np.abs(x - 0.01) <= 0.05) & (np.abs(y + 0.08) <= 0.0175)
    handle = (np.abs(x - 0.02) <= 0.0225) & (np.abs(y + 0.005) <= 0.055) & ~barrel & ~battery
    mask = barrel | battery | handle
    z = np.where(handle, 0.04, 0.05)
    points = np.column_stack([x[mask], y[mask], z[mask]])
    table = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)
    instance = Instance(0, mask, mask_box(mask), points, table.height(points), np.zeros((len(points), 3), np.uint8))
    region = locate_part(instance, table, None, "handle")
    assert region.method == "shape" and region.mask is not None
    found = region.mask & mask
    assert (found & handle).sum() > 0.7 * handle.sum() and (found & handle).sum() > 0.85 * found.sum()
    body = locate_part(instance, table, None, "body")
    assert (body.mask & (barrel | battery)).sum() > 0.9 * (barrel | battery).sum()


def test_a_piece_the_objects_first_fit_puts_off_its_surface_is_joined_when_the_two_fit_together(default_scenario):
    """A black flashlight segments into its body and its head; the body alone, a cylinder, fits the template
    either way round, and the fit that put the head at the tail left the head's piece off the surface
    (e2e scene 110380: the grasp closed on the template's phantom head). Fitted together, the two are one."""
    from handover_drake.perception.parts import complete_instance

    torch = ObjectPlacement("flashlight", "black", 0.9819, [0.149, -0.1438], 88.9)
    view = View(dataclasses.replace(default_scenario, objects=[torch]).validate())
    truth = view.truth[0]
    body = view.instance_of(truth)
    head = [i for i in view.segmentation.instances if i.index != body.index and (i.mask & truth.mask).sum() > 300]
    assert len(head) == 1                                       # the frame splits it in two
    whole, joined, fit = complete_instance(body, view.segmentation, "flashlight")
    assert joined == (head[0].index,)
    assert iou(whole.mask, truth.mask) > 0.9
    assert fit.error_m < 0.005
    assert float(fit.x_W @ np.array([np.cos(np.radians(88.9)), np.sin(np.radians(88.9)), 0.0])) > 0.95


def test_a_touching_neighbour_of_the_same_class_is_not_joined(two_mugs):
    """The joint fit that joins an object's own pieces must not join a neighbour: two cups with touching rims
    each stay one cup."""
    from handover_drake.perception.parts import complete_instance

    cups = [o for o in two_mugs.truth if o.class_name == "cup"]
    for cup in cups:
        instance = two_mugs.instance_of(cup)
        whole, joined, fit = complete_instance(instance, two_mugs.segmentation, "cup")
        assert joined == ()
        assert iou(whole.mask, cup.mask) > 0.8


def test_the_word_model_is_loaded_only_for_a_noun_that_names_no_class(monkeypatch):
    from handover_drake.perception import detector

    loaded = []
    real = detector._minilm

    def counting():
        loaded.append(1)
        return real()

    monkeypatch.setattr(detector, "_minilm", counting)
    matcher = detector.WordMatcher({"mug": ["mug", "cup"], "banana": ["banana"]})
    assert matcher.similarities("mug") == {"mug": 1.0} and matcher.similarities("bananas") == {"banana": 1.0}
    assert loaded == []                                   # names and synonyms: no model
    similar = matcher.similarities("coffee mug")
    assert loaded == [1] and max(similar, key=similar.get) == "mug"
    matcher.similarities("yellow fruit")
    assert loaded == [1]                                  # loaded once


def test_the_detectors_classifier_is_read_once_a_process_and_read_again_when_its_file_changes(tmp_path):
    # Every episode builds its own detector; the examples and their novelty limit (0.1-0.3 s) are made once.
    from handover_drake.perception.detector import InstanceClassifier

    shipped = InstanceClassifier.load()
    assert InstanceClassifier.load() is shipped and CatalogDetector()._classifier is shipped
    path = tmp_path / "detector.npz"
    shipped.save(path)
    copy = InstanceClassifier.load(path)
    assert copy is not shipped and np.array_equal(copy.features, shipped.features)
    assert copy.novelty_limit == shipped.novelty_limit > 0.5
    half = InstanceClassifier.fit(shipped.features[::2], shipped.labels[::2])
    half.save(path)                                      # retrained: another size, read again
    assert len(InstanceClassifier.load(path).features) == len(shipped.features[::2]) < len(shipped.features)
