"""Algorithm 2 on rendered scenes: the cloud, completion, the three preferences, the system."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from scipy.spatial import cKDTree

from handover_drake.evaluation.grasp_protocol import grasp_contacts, project, touches
from handover_drake.grasping.cloud import ObjectCloud, clean_cloud, complete_by_extrusion, masked_points
from handover_drake.grasping.planner import SWEEP_DEPTH_M, plan_grasp
from handover_drake.grasping.point_grid import PointGrid
from handover_drake.messages import GraspResult, ParsedCommand, Selection
from handover_drake.perception.detector import CatalogDetector
from handover_drake.perception.gaze import gaussian_heatmap
from handover_drake.perception.segmentation import TablePlane, segment
from handover_drake.perception.selection import select_object
from handover_drake.person.scene_truth import camera_frame, objects_in_view
from handover_drake.scenario import ObjectPlacement, with_overrides
from handover_drake.settings import intrinsics, planner_config


def rendered(scenario):
    """The scenario's wrist-camera frame, segmented, with the truth per class and the planner's config."""
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    K = intrinsics(scenario)
    segmentation = segment(rgb, depth, K, X_WC)
    truth = {o.class_name: o for o in objects_in_view(station, labels)}
    return dict(scenario=scenario, depth=depth, X_WC=X_WC, K=K, segmentation=segmentation, truth=truth,
                station=station, detector=CatalogDetector(), config=planner_config(scenario))


@pytest.fixture(scope="module")
def scene(default_scenario):
    objects = [ObjectPlacement("mug", "red", 1.0, [-0.05, 0.05], 30.0),
               ObjectPlacement("hammer", "wooden", 1.0, [0.02, -0.13], 10.0)]
    return rendered(dataclasses.replace(default_scenario, objects=objects).validate())


def selection_for(scene, name, part=None, holder=None):
    target = scene["truth"][name]
    heatmap = gaussian_heatmap(tuple(target.centroid), (640, 480))
    return select_object(scene["segmentation"], heatmap, ParsedCommand("", name, part, holder), scene["detector"])


def plan_for(scene, name, config, part=None, holder=None):
    """Algorithm 2 on the object of class `name`, selected by gaze on it, with `config`."""
    return plan_grasp(selection_for(scene, name, part, holder), scene["segmentation"], config)


def test_the_cloud_lies_on_the_true_surface(scene):
    points = masked_points(scene["segmentation"].points_W, scene["truth"]["mug"].mask)
    cleaned, normals = clean_cloud(points, scene["X_WC"][:3, 3])
    mug = next(o for o in scene["station"].objects if o.class_name == "mug")
    p_O = (cleaned - mug.X_WO.translation()) @ mug.X_WO.rotation().matrix()
    radial = np.hypot(p_O[:, 0], p_O[:, 1])
    body = (p_O[:, 2] > 0.01) & (p_O[:, 0] < 0.035)               # off the handle
    # Every body point is on the 40 mm outer wall, the 35 mm inner wall, the rim or the bottom.
    on_surface = (np.abs(radial - 0.04) < 0.004) | (np.abs(radial - 0.035) < 0.004) | (p_O[:, 2] > 0.088) | (p_O[:, 2] < 0.01)
    print(f"{np.mean(on_surface[body]):.1%} of {body.sum()} points within 4 mm of the mug's surface")
    assert np.mean(on_surface[body]) > 0.95
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_extrusion_closes_the_back_of_a_cylinder():
    # The top and the camera-facing half of a cylinder's side, as a camera above and in front sees it.
    angles = np.linspace(-np.pi / 2, np.pi / 2, 40)
    side = np.array([[0.03 * np.cos(a), 0.03 * np.sin(a), z] for a in angles for z in np.arange(0.0, 0.1, 0.005)])
    top = np.array([[r * np.cos(a), r * np.sin(a), 0.1] for r in np.arange(0, 0.03, 0.004) for a in np.linspace(0, 2 * np.pi, 30)])
    points = np.vstack([side, top])
    normals = np.vstack([np.column_stack([np.cos(angles).repeat(20), np.sin(angles).repeat(20), np.zeros(800)]),
                         np.tile([0.0, 0.0, 1.0], (len(top), 1))])
    cloud = complete_by_extrusion(points, normals, TablePlane(np.array([0.0, 0.0, 1.0]), 0.0))
    added = cloud.points[~cloud.observed]
    back = added[added[:, 0] < -0.02]
    assert len(back) > 50                                       # the hidden half is filled in
    assert np.abs(np.hypot(back[:, 0], back[:, 1]) - 0.03).max() < 0.006


def test_robot_part_grasps_land_on_the_part(scene):
    result = plan_grasp(selection_for(scene, "mug", "handle", "robot"), scene["segmentation"], scene["config"])
    assert result.ok, result.reason
    pixels = project(grasp_contacts(result.grasp)[:2], scene["X_WC"], scene["K"])
    assert touches(pixels, scene["truth"]["mug"].part_masks["handle"]).all()


def test_human_part_grasps_keep_off_the_part(scene):
    result = plan_grasp(selection_for(scene, "mug", "handle", "human"), scene["segmentation"], scene["config"])
    assert result.ok, result.reason
    handle = masked_points(scene["segmentation"].points_W, scene["truth"]["mug"].part_masks["handle"])
    from handover_drake.grasping.cograsp import gripper_points
    clearance = cKDTree(handle).query(gripper_points(result.grasp.X_WG, result.grasp.width_m))[0].min()
    assert clearance >= scene["config"].human_clearance_m - 1e-6


@pytest.mark.parametrize("samples, seed", [(3, 2), (3, 9)])
def test_a_second_sample_where_the_preference_leaves_the_robot_only_when_the_first_found_nothing(
        scene, samples, seed):
    # Three first contacts over the whole mug (seed 2) find no grasp off its handle; a second sample,
    # every first contact off the handle, finds some. Three others (seed 9) find grasps: the plan stays.
    from handover_drake.grasping.cograsp import pad_points

    selection = selection_for(scene, "mug", "handle", "human")
    handle = masked_points(scene["segmentation"].points_W, scene["truth"]["mug"].part_masks["handle"])
    plans = {}
    for fallback in (False, True):
        config = dataclasses.replace(scene["config"], samples=samples, seed=seed, region_fallback=fallback,
                                     human_hold_clearance_m=1.0)     # no last resort: the second sample alone
        result = plan_grasp(selection, scene["segmentation"], config)
        plans[fallback] = (result.grasp, *result.runners_up) if result.ok else ()
        for grasp in plans[fallback]:
            clearance = cKDTree(handle).query(pad_points(grasp.X_WG, grasp.width_m))[0].min()
            assert clearance >= config.human_min_clearance_m - 1e-6
    if not plans[False]:
        assert len(plans[True]) >= 1
    else:
        assert len(plans[True]) == len(plans[False])
        assert np.allclose(plans[True][0].X_WG, plans[False][0].X_WG)
    assert (seed, bool(plans[False])) in ((2, False), (9, True))       # the two cases are both tested


def test_a_plain_sample_whose_every_pair_collides_falls_back_to_the_robots_region(scene):
    # e2e 70046/0: a small clamp against a mug, every antipodal pair of the plain sample met the mug or the
    # clamp's own other arm, and the plan ended "no collision-free grasp" before the second sample ran. One
    # first contact (seed 6) on the hammer does the same here; the region's sample finds grasps off its head.
    from handover_drake.grasping.cograsp import pad_points

    selection = selection_for(scene, "hammer", "head", "human")
    head = masked_points(scene["segmentation"].points_W, scene["truth"]["hammer"].part_masks["head"])
    results = {}
    for fallback in (False, True):
        config = dataclasses.replace(scene["config"], samples=1, seed=6, region_fallback=fallback)
        results[fallback] = plan_grasp(selection, scene["segmentation"], config)
    assert not results[False].ok and results[False].reason.startswith("no collision-free antipodal grasp")
    assert results[True].ok, results[True].reason
    for grasp in (results[True].grasp, *results[True].runners_up):
        assert cKDTree(head).query(pad_points(grasp.X_WG, grasp.width_m))[0].min() >= 0.012 - 1e-6


def test_a_plan_with_one_grasp_gets_alternatives_from_another_sample_and_keeps_its_grasp(scene):
    # Five first contacts (seed 1) leave one feasible grasp off the mug's handle: nothing to try if
    # its approach is blocked. Another sample adds alternatives of the same margins; the grasp stays.
    from handover_drake.grasping.cograsp import pad_points

    selection = selection_for(scene, "mug", "handle", "human")
    handle = masked_points(scene["segmentation"].points_W, scene["truth"]["mug"].part_masks["handle"])
    plans = {}
    for least in (0, 3):
        config = dataclasses.replace(scene["config"], samples=5, seed=1, min_alternatives=least)
        result = plan_grasp(selection, scene["segmentation"], config)
        assert result.ok, result.reason
        plans[least] = (result.grasp, *result.runners_up)
    assert len(plans[0]) == 1 and len(plans[3]) >= 3
    assert np.allclose(plans[3][0].X_WG, plans[0][0].X_WG)
    for grasp in plans[3]:
        assert cKDTree(handle).query(pad_points(grasp.X_WG, grasp.width_m))[0].min() >= config.human_clearance_m - 1e-6


@pytest.fixture(scope="module")
def bowl_scene(default_scenario):
    objects = [ObjectPlacement("bowl", "blue", 1.0, [-0.03, 0.04], 0.0)]
    scenario = dataclasses.replace(default_scenario, objects=objects).validate()
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    K = intrinsics(scenario)
    segmentation = segment(rgb, depth, K, X_WC)
    return dict(depth=depth, X_WC=X_WC, K=K, segmentation=segmentation, station=station,
                truth={o.class_name: o for o in objects_in_view(station, labels)}, detector=CatalogDetector(),
                config=planner_config(scenario))


@pytest.mark.parametrize("part, holder", [("rim", "human"), (None, None)])
def test_a_bowl_whose_rim_is_the_persons_is_held_low_on_its_wall(bowl_scene, part, holder):
    # The rim runs all round: no finger reaches the wall below it without passing it, so no grasp keeps
    # the whole gripper 6 mm off it. Last resort: where the pads hold it (contacts, pad centres) keeps
    # 1.2 cm off the rim, the fingers pass it without touching it. Judged on the true part surfaces.
    from handover_drake.evaluation.part_truth import PartSurfaces

    result = plan_grasp(selection_for(bowl_scene, "bowl", part, holder), bowl_scene["segmentation"], bowl_scene["config"])
    assert result.ok, result.reason
    surfaces = PartSurfaces.of(bowl_scene["station"].objects[0])
    for grasp in (result.grasp, *result.runners_up):
        rim = surfaces.distances(grasp_contacts(grasp))["rim"]
        print(f"rim {rim.min() * 100:.1f} cm from where the pads hold it")
        assert rim.min() >= 0.01
    if holder == "human":
        assert "the pads hold it 1.2 cm off the person's part" in result.reason


def test_a_box_tight_between_walls_has_grasps_only_without_the_fingers_outer_margin():
    # A 4 cm box with walls as tall 25 mm off its four sides: the 21 mm fingers (opened 2 mm past the box)
    # fit between, not with 4 mm more.
    from test_grasping_antipodal import box_cloud

    from handover_drake.grasping.antipodal import sample_grasps

    points, normals = box_cloud((0.04, 0.04, 0.05), (0.5, 0.0, 0.0))
    gap, ys, zs = 0.045, np.arange(-0.08, 0.08, 0.003), np.arange(0.0, 0.05, 0.003)
    a, z = (v.ravel() for v in np.meshgrid(ys, zs))
    walls = np.vstack([np.column_stack([0.5 + side * gap + 0 * a, a, z]) for side in (-1, 1)]
                      + [np.column_stack([0.5 + a, side * gap + 0 * a, z]) for side in (-1, 1)])
    scene = np.vstack([walls, points])
    kept = lambda margin: sample_grasps(points, normals, scene, np.array([0.0, 0.0, 1.0]), 0.0,  # noqa: E731
                                        np.random.default_rng(0), samples=60, outside_m=margin)
    assert kept(0.004) == [] and len(kept(0.0)) > 0


def test_when_no_grasp_keeps_the_fingers_outer_margin_the_plan_is_made_without_it(scene, monkeypatch):
    from handover_drake.grasping import planner

    real, margins = planner._sampled_plan, []

    def tight(problem, *rest):                               # no grasp keeps any margin, as between walls
        margins.append(problem.config.finger_outside_margin_m)
        result = real(problem, *rest)
        if problem.config.finger_outside_margin_m > 0 and result.ok:
            return GraspResult(False, "no collision-free antipodal grasp on the object")
        return result

    monkeypatch.setattr(planner, "_sampled_plan", tight)
    result = plan_for(scene, "mug", scene["config"])
    assert margins == [pytest.approx(0.004), 0.0] and result.ok
    assert result.reason.endswith("; the fingers' 4 mm outer margin relaxed (with it: no collision-free antipodal "
                                  "grasp on the object)")
    margins.clear()
    nothing = plan_grasp(Selection(False, "nothing in view"), scene["segmentation"], scene["config"])
    assert not nothing.ok and margins == []             # a failure no margin changes: never sampled


def test_open_fingers_that_would_land_on_a_neighbour_block_the_grasp(scene):
    # A 2 cm block grasped from above; a 1 cm high neighbour 3.5 cm beside it across the closing
    # direction: the closed fingers clear it, the open ones (85 mm, or 5.4 / 4.4 cm) come down on it.
    from handover_drake.grasping.antipodal import GraspCandidate, grasp_pose
    from handover_drake.grasping.planner import approach_opening

    table = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)
    X_WG = grasp_pose(np.array([0.5, 0.0, 0.02]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    candidate = GraspCandidate(np.array([0.49, 0.0, 0.01]), X_WG[:3, 2], X_WG[:3, 0], 0.024, X_WG, 1.0)
    xs, ys, zs = np.meshgrid(np.arange(0.535, 0.555, 0.003), np.arange(-0.01, 0.01, 0.003), np.arange(0.0, 0.01, 0.003))
    neighbour = PointGrid(np.column_stack([xs.ravel(), ys.ravel(), zs.ravel()]))
    config = scene["config"]
    assert config.open_fingers_at_grasp
    unchecked = dataclasses.replace(config, open_fingers_at_grasp=False)     # only down to 3 cm above it
    assert approach_opening(candidate, neighbour, neighbour, table, unchecked) == (pytest.approx(0.085), True)
    # Checked down to the grasp, no opening clears it: the narrowest, ranked after every clear grasp.
    assert approach_opening(candidate, neighbour, neighbour, table, config) == (pytest.approx(0.044), False)
    far = PointGrid(neighbour.data + [0.05, 0.0, 0.0])                  # 8.5 cm away: clear fully open
    assert approach_opening(candidate, far, far, table, config) == (pytest.approx(0.085), True)


def test_fingers_opened_for_the_grasp_pass_a_neighbour_the_full_stroke_lands_on(scene):
    # Table 5's scene 42: a knife between a bowl, a pan's handle and a toy plane was blocked on every
    # approach with the fingers spread 85 mm. A 2.4 cm grasp, a 4 cm tall neighbour beside it (the fingers'
    # outer faces 4 mm further out against it): 5.4-6.4 cm away the fingers open to the grasp's width + 3 cm
    # pass; 4.9-5.9 cm away, + 2 cm; 3.8-4.8 cm, none.
    from handover_drake.grasping.antipodal import GraspCandidate, grasp_pose
    from handover_drake.grasping.planner import approach_opening

    table = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)
    X_WG = grasp_pose(np.array([0.5, 0.0, 0.02]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    candidate = GraspCandidate(np.array([0.49, 0.0, 0.01]), X_WG[:3, 2], X_WG[:3, 0], 0.024, X_WG, 1.0)
    config = scene["config"]
    for near_m, opening in ((0.054, 0.054), (0.049, 0.044), (0.038, None)):     # None: blocked on the way down
        xs, ys, zs = np.meshgrid(np.arange(0.5 + near_m, 0.51 + near_m, 0.003), np.arange(-0.01, 0.01, 0.003),
                                 np.arange(0.0, 0.04, 0.003))
        neighbour = PointGrid(np.column_stack([xs.ravel(), ys.ravel(), zs.ravel()]))
        found = approach_opening(candidate, neighbour, neighbour, table, config)
        assert found == ((None, False) if opening is None else (pytest.approx(opening), True)), near_m


def test_the_open_fingers_come_down_clear_of_the_object_itself(default_scenario):
    # Table 6 exploration, a mug alone (seed 55820): its rim taken at 45 degrees with the fingers 85 mm apart put
    # the inner finger on the far wall; the arm was blocked twice, pushed the mug and closed on nothing five
    # times. Every planned grasp's fingers, at the opening they approach with, clear the mug's true surface on
    # their last 1.5 cm down to the grasp (the truth only judges).
    from handover_drake.grasping.antipodal import collides_many
    from handover_drake.models.catalog import load_catalog
    from handover_drake.perception.template_fit import dense_surface

    scene = dataclasses.replace(default_scenario.scene, seed=55820, count=1, classes=["mug"], copies=0)
    mug = rendered(dataclasses.replace(default_scenario, scene=scene, objects=[]).validate())
    result = plan_for(mug, "mug", mug["config"])
    assert result.ok
    placed = mug["station"].objects[0]
    X_WO = placed.X_WO.GetAsMatrix4()
    surface = PointGrid(dense_surface(load_catalog().get("mug")).points * placed.scale
                        @ X_WO[:3, :3].T + X_WO[:3, 3])
    landed = []
    for grasp in (result.grasp, *result.runners_up):
        down = np.repeat(grasp.X_WG[None], 2, axis=0)
        down[0, :3, 3] -= 0.015 * grasp.approach_W
        landed.append(bool(np.any(collides_many(down, grasp.opening_m or 0.085, surface, None, 0.0))))
    print(f"{sum(landed)} of {len(landed)} grasps' open fingers land on the mug; openings "
          f"{[round((g.opening_m or 0.085) * 1000) for g in (result.grasp, *result.runners_up)]} mm")
    assert not any(landed)


def test_the_pads_close_onto_their_contacts_before_any_other_part_of_the_object(default_scenario):
    # Table 6 exploration, a drill alone held by the person at its handle (seed 55821): its grasp on the
    # handle where it meets the body put the body's underside in one pad's way; the finger stopped there,
    # closed to 40 mm on a 24 mm grasp with only its tip on the drill, and the drill turned on the lift.
    # Judged on the drill's true surface: no point of it lies in either pad's sweep deeper than 6 mm past the
    # planned face (the scatter of a contact's own surface), where the unchecked plan holds a dozen.
    from handover_drake.gripper import FINGER_HALF_WIDTH_M, PAD_HALF_DEPTH_M
    from handover_drake.grasping.antipodal import FINGER_BACK_M
    from handover_drake.models.catalog import load_catalog
    from handover_drake.perception.template_fit import dense_surface

    scene = dataclasses.replace(default_scenario.scene, seed=55821, count=1, classes=["power_drill"], copies=0)
    drill = rendered(dataclasses.replace(default_scenario, scene=scene, objects=[]).validate())
    placed = drill["station"].objects[0]
    X_WO = placed.X_WO.GetAsMatrix4()
    surface = dense_surface(load_catalog().get("power_drill")).points * placed.scale @ X_WO[:3, :3].T + X_WO[:3, 3]

    def in_the_way(grasp) -> int:
        local = (surface - grasp.X_WG[:3, 3]) @ grasp.X_WG[:3, :3]
        band = local[(np.abs(local[:, 1]) <= FINGER_HALF_WIDTH_M) & (local[:, 2] >= -FINGER_BACK_M)
                     & (local[:, 2] <= PAD_HALF_DEPTH_M)]
        depth = np.abs(band[:, 0]) - grasp.width_m / 2
        return int(np.sum((depth > 0.006) & (np.abs(band[:, 0]) <= (grasp.opening_m or 0.085) / 2)))

    standard = load_catalog().get("power_drill").standard_part
    checked = plan_for(drill, "power_drill", dataclasses.replace(drill["config"], sweep_depth_m=SWEEP_DEPTH_M),
                       standard, "human")
    unchecked = plan_for(drill, "power_drill", drill["config"], standard, "human")
    assert checked.ok and unchecked.ok
    print(f"true surface in the pads' way: checked {in_the_way(checked.grasp)} points "
          f"({checked.grasp.width_m * 1000:.1f} mm), unchecked {in_the_way(unchecked.grasp)} "
          f"({unchecked.grasp.width_m * 1000:.1f} mm)")
    assert in_the_way(unchecked.grasp) >= 5
    assert in_the_way(checked.grasp) == 0


def test_a_heavy_object_is_not_held_where_its_weight_twists_it_out_of_the_pads(default_scenario):
    # e2e 70040/0: a drill standing on its handle taken at the end of its barrel turned out of the pads
    # on the lift (0.9 kg, 7.7 cm from the grasp). The same grasp wins this scene's plan without the check
    # (sampler seed 2; the arm's gap to the mug's spheres not ranked, `arm_gaps`, which puts another first).
    objects = [ObjectPlacement("power_drill", "yellow", 1.0, [0.0, 0.0], 30.0),
               ObjectPlacement("mug", "red", 1.0, [-0.05, 0.15], 30.0)]
    drill = rendered(dataclasses.replace(default_scenario, objects=objects).validate())
    config = dataclasses.replace(drill["config"], seed=2, arm_gaps=None)
    checked = plan_for(drill, "power_drill", dataclasses.replace(config, load_check=False))
    unchecked = plan_for(drill, "power_drill", dataclasses.replace(config, max_twist_ratio=np.inf, load_check=False))
    by_load = plan_for(drill, "power_drill", dataclasses.replace(config, max_twist_ratio=np.inf, load_check=True))
    assert checked.ok and unchecked.ok and by_load.ok
    assert unchecked.grasp.twist_ratio > 1.5
    assert checked.grasp.twist_ratio < 1.0
    # The load check (`grasp_quality`) alone keeps off that grasp too: its pads resist what it picks.
    assert by_load.grasp.twist_ratio < 1.0 and by_load.grasp.load_ratio <= 1.0
    assert all(g.twist_ratio is not None for g in (checked.grasp, *checked.runners_up))


def test_a_plan_whose_grasps_would_not_hold_takes_one_that_does_from_another_sample(default_scenario):
    # Table 6, small clamp, its handles the person's (seed 50001): every reachable grasp of a first sample
    # of 10 pairs (seed 8) pinches the jaw in the pads' last few mm (a 45 degree approach like it dropped
    # on the lift). Another sample has grasps from above that fill the pads 10 mm deep: one goes first.
    from handover_drake.grasping.planner import holds

    scene = dataclasses.replace(default_scenario.scene, seed=50001, count=1, classes=["small_clamp"], copies=0)
    clamp = rendered(dataclasses.replace(default_scenario, scene=scene, objects=[]).validate())
    config = dataclasses.replace(clamp["config"], samples=10, seed=8)
    alone = plan_for(clamp, "small_clamp", dataclasses.replace(config, region_fallback=False), "handles", "human")
    plan = plan_for(clamp, "small_clamp", config, "handles", "human")
    assert alone.ok and not holds(config, alone.grasp) and alone.grasp.engagement < config.min_engagement
    assert plan.ok and holds(config, plan.grasp) and plan.grasp.engagement >= 0.3
    assert plan.grasp.approach_W[2] < -0.95                   # from above


def test_a_knife_whose_handle_is_the_persons_is_taken_by_its_blade_from_above(default_scenario):
    # The 3 mm blade lying on the table, pinched across its width by its edges: the pads come down until
    # their tips are just above the table (`antipodal.table_shifts`), the blade 0.5 mm inside them. Sliding back until the tips were 2 mm up
    # left no grasp on the blade at all, and none off the handle.
    objects = [ObjectPlacement("knife", "black", 1.0, [0.0, 0.02], 20.0)]
    knife = rendered(dataclasses.replace(default_scenario, objects=objects).validate())
    plan = plan_for(knife, "knife", knife["config"], "handle", "human")
    assert plan.ok, plan.reason
    assert plan.grasp.approach_W[2] < -0.9 and plan.grasp.width_m < 0.04     # across the blade, from above
    tips = plan.grasp.X_WG[2, 3] - 0.018 - knife["segmentation"].table.height(plan.grasp.X_WG[:3, 3])
    assert tips < 0.0015


def test_an_apple_is_not_held_by_its_stem(default_scenario):
    # e2e 70030/0: with no part stated, CoGrasp put the pads on the apple's 5 mm stem (far from the hands
    # it predicts on the body); they squeezed it out and knocked the apple about. A part under 1% of the
    # object's box (a stem, a trigger) is tried after every other grasp. The rule alone here: the pads' sweep
    # check (`closes_onto_contacts`, opt-in) keeps them off the stem too (the apple's top is in their way), so
    # the plan without either is the stem, and with that check alone the body.
    apple = rendered(with_overrides(default_scenario, seed=70030))
    config = dataclasses.replace(apple["config"], min_engagement=0.0)
    plans = {penalty: plan_for(apple, "apple", dataclasses.replace(config, small_part_penalty=penalty,
                                                                   sweep_depth_m=None))
             for penalty in (0.0, config.small_part_penalty)}
    assert plans[0.0].ok and plans[0.0].grasp.width_m < 0.015            # the stem, without the rule
    held = plans[config.small_part_penalty]
    assert held.ok and all(g.width_m > 0.05 for g in (held.grasp, *held.runners_up))   # the body
    swept = plan_for(apple, "apple", dataclasses.replace(config, small_part_penalty=0.0, sweep_depth_m=SWEEP_DEPTH_M))
    assert swept.ok and swept.grasp.width_m > 0.05


def test_no_preference_grasps_leave_the_standard_area_free_and_reach(scene):
    result = plan_grasp(selection_for(scene, "hammer"), scene["segmentation"], scene["config"])
    assert result.ok and result.hands, result.reason
    pixels = project(grasp_contacts(result.grasp), scene["X_WC"], scene["K"])
    assert not touches(pixels, scene["truth"]["hammer"].part_masks["handle"]).any()
    assert result.grasp.q is not None and np.abs(result.grasp.q[2]) <= np.pi


def test_nothing_to_grasp_is_a_defined_outcome(scene):
    missing = select_object(scene["segmentation"], None, ParsedCommand("", "teapot"), scene["detector"])
    result = plan_grasp(missing, scene["segmentation"], scene["config"])
    assert not result.ok and "teapot" in result.reason


def test_grasp_planner_system_latches_a_plan_per_selection(scene):
    from handover_drake.systems.grasp_planner import GraspPlanner
    system = GraspPlanner(scene["config"])
    context = system.CreateDefaultContext()
    system.GetInputPort("segmentation").FixValue(context, scene["segmentation"])
    system.GetInputPort("selection").FixValue(context, selection_for(scene, "mug", "handle", "human"))
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.15)
    result = system.GetOutputPort("grasp").Eval(context)
    assert result.ok and result.setting == "human part" and result.grasp.X_WG.shape == (4, 4)
    # The same object looked at again for the supervisor's second try: planned again, with new samples.
    selection = dataclasses.replace(selection_for(scene, "mug", "handle", "human"), attempt=1)
    system.GetInputPort("selection").FixValue(context, selection)
    simulator.AdvanceTo(0.35)
    again = system.GetOutputPort("grasp").Eval(context)
    assert again.ok and again.attempt == 1 and system.first_result(context).attempt == 0
    assert not np.allclose(again.grasp.X_WG, result.grasp.X_WG)


def test_learned_backends_run_tiny_random_networks_from_paths(scene, tmp_path):
    import torch
    from torch import nn

    from handover_drake.grasping.cloud import TorchCompletionBackend
    from handover_drake.grasping.learned import TorchGraspScorer, TorchHandPredictor
    torch.manual_seed(0)

    class PointsToPoints(nn.Module):          # a PoinTr stand-in: (1, N, 3) -> (1, 64, 3)
        def __init__(self):
            super().__init__()
            self.encode, self.decode = nn.Linear(3, 16), nn.Linear(16, 64 * 3)

        def forward(self, x):
            return self.decode(self.encode(x).max(dim=1).values).view(1, 64, 3) * 0.1

    class HandNet(nn.Module):                 # a GraspTTA stand-in: (1, N, 3) -> (1, 4, 6)
        def __init__(self):
            super().__init__()
            self.encode, self.decode = nn.Linear(3, 16), nn.Linear(16, 4 * 6)

        def forward(self, x):
            return self.decode(self.encode(x).max(dim=1).values).view(1, 4, 6)

    scorer_net = nn.Sequential(nn.Linear(10, 16), nn.ReLU(), nn.Linear(16, 1), nn.Flatten(-2))
    for name, net in (("completion", PointsToPoints()), ("hands", HandNet()), ("scorer", scorer_net)):
        torch.save(net.state_dict(), tmp_path / f"{name}.pt")
    completion = TorchCompletionBackend(tmp_path / "completion.pt", PointsToPoints())
    scorer = TorchGraspScorer(tmp_path / "scorer.pt", nn.Sequential(nn.Linear(10, 16), nn.ReLU(), nn.Linear(16, 1),
                                                                   nn.Flatten(-2)))
    hands = TorchHandPredictor(tmp_path / "hands.pt", HandNet())
    points = masked_points(scene["segmentation"].points_W, scene["truth"]["hammer"].mask)
    cleaned, normals = clean_cloud(points, scene["X_WC"][:3, 3])
    completed = completion(cleaned, normals, scene["X_WC"][:3, 3])
    assert (~completed.observed).sum() == 64 and len(completed.normals) == len(completed.points)
    result = plan_grasp(selection_for(scene, "hammer"), scene["segmentation"], scene["config"],
                        grasp_scorer=scorer, hand_predictor=hands)
    assert result.ok, result.reason
    assert len(result.hands) == 4                       # the network's hands were used
    with pytest.raises(FileNotFoundError, match="not found"):
        TorchGraspScorer(tmp_path / "missing.pt", scorer_net)


@pytest.mark.parametrize("name, scale, chord", [("fish_can", 1.05, True), ("chef_can", 0.95, False)])
def test_a_can_wider_than_the_stroke_is_taken_across_a_chord_or_pinched_by_its_rim(default_scenario, name, scale,
                                                                                    chord):
    # YCB's tuna fish can is 85.6 mm across, the master chef can 102 mm: the 2F-85 opens 85 mm. Their lids
    # are recessed inside a raised rim 5 mm across, which the pads can pinch, one finger in the recess. The
    # fish can is taken across a chord instead, at the pads' side edges, its side in their depth; the chef
    # can's chords within the stroke lean more than 30 degrees off its normals (the squeeze would take more
    # than 0.58 of the pads' friction): its rim.
    scene = rendered(dataclasses.replace(default_scenario, objects=[
        ObjectPlacement(name, "blue", scale, [0.0, 0.0], 0.0)]).validate())
    result = plan_for(scene, name, dataclasses.replace(scene["config"], chords=True))
    assert result.ok, result.reason
    can = next(o for o in scene["station"].objects if o.class_name == name)
    radius = {"fish_can": 0.043, "chef_can": 0.051}[name] * scale
    for grasp in (result.grasp,) + result.runners_up[:2]:
        p_O = can.X_WO.inverse() @ grasp.contact_W
        assert radius - 0.008 < np.hypot(p_O[0], p_O[1]) < radius + 0.003, (p_O, grasp.X_WG[:3, 2])
        assert grasp.X_WG[2, 2] < -0.5                               # from above
        if chord:
            assert 0.07 < grasp.width_m <= 0.085 and grasp.engagement > 0.4    # across the can, its side
        else:
            assert grasp.width_m < 0.016                             # across the rim, not the can


def test_an_object_wider_than_the_stroke_everywhere_is_refused_with_its_width():
    # A drum 92 mm across and 60 mm high with a flat lid: no two contacts within the stroke face each other.
    from handover_drake.grasping.planner import no_candidate_reason

    angles = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    heights = np.linspace(0.003, 0.06, 20)
    a, z = np.meshgrid(angles, heights)
    side = np.column_stack([0.046 * np.cos(a.ravel()), 0.046 * np.sin(a.ravel()), z.ravel()])
    side_normals = np.column_stack([np.cos(a.ravel()), np.sin(a.ravel()), np.zeros(a.size)])
    r, b = np.meshgrid(np.linspace(0.0, 0.044, 12), angles)
    top = np.column_stack([r.ravel() * np.cos(b.ravel()), r.ravel() * np.sin(b.ravel()), np.full(r.size, 0.06)])
    cloud = ObjectCloud(np.vstack([side, top]), np.vstack([side_normals, np.tile([0.0, 0.0, 1.0], (len(top), 1))]),
                        np.ones(len(side) + len(top), bool))
    selection = Selection(True, "", object_label="paint_drum")
    reason = no_candidate_reason(selection, cloud, TablePlane(np.array([0.0, 0.0, 1.0]), 0.0))
    across_cm = float(reason.split(" is ")[1].split(" cm")[0])
    assert reason.startswith("the paint drum is ") and 8.6 <= across_cm <= 9.3, reason
    assert reason.endswith("the gripper opens 8.5 cm")


def test_a_ball_wider_than_the_stroke_is_refused_with_its_width_despite_a_scans_stray_inner_faces():
    # Held-out set 3's softball (a Columbia grasp database scan, 10.1 cm): a few faces inside the mesh near
    # its cut base pair 4.5 cm apart, so the narrowest pair of all said "no collision-free antipodal grasp".
    # A 10 cm ball and 50 of its 2,800 points, two patches inside it facing each other 4.5 cm apart.
    from handover_drake.grasping.antipodal import narrowest_antipodal_width
    from handover_drake.grasping.planner import no_candidate_reason

    rng = np.random.default_rng(3)
    normals = rng.normal(size=(3000, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    normals = normals[normals[:, 2] > -0.8]
    points = normals * 0.05 + [0.0, 0.0, 0.05]
    y, z = np.meshgrid(np.linspace(-0.006, 0.006, 5), np.linspace(0.01, 0.02, 5))
    stray = [np.column_stack([np.full(y.size, x), y.ravel(), z.ravel()]) for x in (0.02, -0.025)]
    stray_normals = [np.tile([sign, 0.0, 0.0], (y.size, 1)) for sign in (1.0, -1.0)]
    cloud = ObjectCloud(np.vstack([points, *stray]), np.vstack([normals, *stray_normals]),
                        np.ones(len(points) + 2 * y.size, bool))
    selection = Selection(True, "", object_label="softball")
    table = TablePlane(np.array([0.0, 0.0, 1.0]), 0.0)
    reason = no_candidate_reason(selection, cloud, table)
    assert reason.startswith("the softball is ") and reason.endswith("the gripper opens 8.5 cm"), reason
    assert 8.6 <= float(reason.split(" is ")[1].split(" cm")[0]) <= 10.1
    assert narrowest_antipodal_width(cloud.points, cloud.normals, table.normal) < 0.05   # the narrowest of all


def test_voxel_keys_order_and_group_points_as_the_voxel_rows_do():
    # `cell_keys` stands in for np.unique(axis=0) of the voxel indices (which sorts rows as records): the same
    # first point per voxel, the same voxel of each point and the same counts, negative coordinates included.
    from handover_drake.grasping.planner import cell_keys
    rng = np.random.default_rng(4)
    for cell_m in (0.005, 0.04):
        points = rng.normal(size=(5000, 3)) * 0.2 + [-0.3, 0.1, 0.8]
        rows = np.unique(np.floor(points / cell_m).astype(np.int64), axis=0, return_index=True,
                         return_inverse=True, return_counts=True)
        keys = np.unique(cell_keys(points, cell_m), return_index=True, return_inverse=True, return_counts=True)
        assert len(keys[0]) > 100
        for a, b in zip(rows[1:], keys[1:]):
            assert np.array_equal(np.ravel(a), b)


def test_a_ledge_in_a_pads_way_is_found_and_the_contacts_own_surface_is_not():
    # A 30 mm block gripped across its width (pads at +-16 mm), approached from above; a ledge standing out
    # 12 mm on the +x side at the pads' tips is met by that pad before the block's face; a bump of 4 mm
    # (a scan's scatter, a rounded face) is the contact's own surface.
    from handover_drake.grasping.antipodal import GraspCandidate, grasp_pose
    from handover_drake.grasping.planner import closes_onto_contacts

    X_WG = grasp_pose(np.zeros(3), np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0]))
    candidate = GraspCandidate(np.array([-0.015, 0.0, 0.0]), X_WG[:3, 2], X_WG[:3, 0], 0.032, X_WG, 1.0)
    grid = np.stack(np.meshgrid(np.linspace(-0.015, 0.015, 13), np.linspace(-0.02, 0.02, 17),
                                np.linspace(-0.03, 0.03, 25), indexing="ij"), axis=-1).reshape(-1, 3)
    block = grid[(np.abs(grid[:, 0]) > 0.014) | (np.abs(grid[:, 1]) > 0.019) | (np.abs(grid[:, 2]) > 0.029)]
    # The pads' tips are at +18 mm along the approach, which points down (-z): the ledge at z = -15 mm.
    ledge = np.array([[0.016 + d, y, -0.015] for d in np.arange(0.0, 0.0121, 0.002) for y in (-0.005, 0.0, 0.005)])
    bump = np.array([[0.016 + d, 0.0, 0.0] for d in (0.002, 0.004)])
    assert closes_onto_contacts(candidate, 0.085, PointGrid(block))
    assert closes_onto_contacts(candidate, 0.085, PointGrid(np.vstack([block, bump])))
    assert not closes_onto_contacts(candidate, 0.085, PointGrid(np.vstack([block, ledge])))
    assert closes_onto_contacts(candidate, 0.085, PointGrid(np.vstack([block, ledge])), depth_m=0.015)


@pytest.fixture(scope="module")
def clamp_by_a_tall_neighbour(default_scenario):
    """e2e exploration scene 170916 (`--seed 100`): a large clamp, its handles the person's, beside a tall neighbour."""
    return rendered(with_overrides(default_scenario, seed=170916))


def _arm_gaps(scenario, plan, config, grasp):
    """The arm's own spheres' smallest gap to the plan's obstacle spheres at the grasp and at its pre-grasp."""
    from handover_drake.arm_model import ArmModel
    from handover_drake.grasping.planner import reach
    X_pre = grasp.X_WG.copy()
    X_pre[:3, 3] -= config.pregrasp_m * grasp.X_WG[:3, 2]
    Q = np.array([grasp.q, reach(X_pre, config, grasp.q)])
    centres = np.array([o.centre_W for o in plan.obstacles])
    radii = np.array([o.radius_m for o in plan.obstacles])
    return ArmModel.for_scenario(scenario).obstacle_gaps_many(Q, centres, radii)


def test_a_grasp_whose_wrist_would_meet_a_neighbours_obstacle_spheres_goes_after_one_whose_arm_is_clear(
        clamp_by_a_tall_neighbour):
    # The controller keeps the arm's spheres off the scene's obstacle spheres; the planner checked only the
    # gripper against the scene. Straight down onto the clamp the wrist's spheres end 1 cm inside a tall
    # neighbour's (four grasps "blocked" 0.8-2.2 cm short, nothing touched). The plan's first grasp now keeps
    # the arm 3 cm off them at the pre-grasp and the grasp (another sample's, the plan had none).
    scene = clamp_by_a_tall_neighbour
    config = scene["config"]
    plan = plan_for(scene, "large_clamp", config, "handles", "human")
    before = plan_for(scene, "large_clamp", dataclasses.replace(config, arm_gaps=None), "handles", "human")
    assert plan.ok and before.ok and len(plan.obstacles) > 50
    assert _arm_gaps(scene["scenario"], before, config, before.grasp).min() < 0.0
    gap = _arm_gaps(scene["scenario"], plan, config, plan.grasp).min()
    assert gap >= config.arm_clearance_m and plan.grasp.arm_gap_m == pytest.approx(gap)
    assert before.grasp.arm_gap_m is None                            # not checked
    assert plan.grasp.load_ratio <= config.max_load_ratio            # and it holds the clamp
