"""In physics: the gripper grasps, lifts and holds an object; a whole pick and handover to the hand."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from handover_drake.diagram import build_motion_diagram
from handover_drake.evaluation.motion import report_from_loggers
from handover_drake.evaluation.stability_protocol import run_stability_trial
from handover_drake.messages import ParsedCommand
from handover_drake.perception.detector import CatalogDetector
from handover_drake.perception.gaze import gaussian_heatmap
from handover_drake.perception.segmentation import segment
from handover_drake.person.scene_truth import camera_frame, objects_in_view
from handover_drake.pipeline import select_and_plan
from handover_drake.scenario import with_overrides
from handover_drake.settings import intrinsics, planner_config

# Our two cans (YCB chef can 102 mm, fish can 86 mm across) are wider than the 85 mm stroke (the pads pinch
# their rims, below); the cup is the can-like cylinder (76 mm) the gripper can close on.
CAN = {"class": "cup", "setting": "no_part", "seed": 50000}


def test_the_gripper_grasps_lifts_and_holds_a_can(default_scenario):
    result = run_stability_trial(CAN, default_scenario)
    assert result["success"], result
    assert result["slip_m"] < 0.01 and result["lifted"]
    assert min(result["contacts"]["at_end"]["squeeze_n"].values()) > 30.0      # both pads still squeeze it


def test_a_can_wider_than_the_stroke_is_lifted_by_its_rim(default_scenario):
    # The master chef can is 92-107 mm across: the pads pinch the rim round its recessed lid (5 mm across),
    # and the fingers close to about 4 mm, where a judge by the fingers' width saw nothing held.
    result = run_stability_trial({"class": "chef_can", "setting": "no_part", "seed": 50001}, default_scenario)
    assert result["success"], result
    assert result["grasp"]["planned_width_mm"] < 16.0 and result["final_width_mm"] < 12.0
    assert result["slip_m"] < 0.01 and min(result["contacts"]["at_end"]["squeeze_n"].values()) > 30.0


def test_a_fish_cans_rim_is_pinched_where_the_tilted_fingers_meet_it_at_their_pads(default_scenario, monkeypatch):
    # Table 6 tuning, fish can 50001: the rim taken with the fingers tilted 40 degrees, one finger's tip on the
    # rim ahead of its pad (the can's cloud 6-14 mm past the pad's face at the finger's edge). The pads
    # pinched it at their tips and it slid on the lift; with the pads' sweep checked (opt-in,
    # `closes_onto_contacts`) a grasp whose pads meet the rim first holds.
    import handover_drake.settings as settings
    from handover_drake.grasping.planner import SWEEP_DEPTH_M

    plain = settings.planner_config
    monkeypatch.setattr(settings, "planner_config", lambda scenario: dataclasses.replace(
        plain(scenario), sweep_depth_m=SWEEP_DEPTH_M))
    result = run_stability_trial({"class": "fish_can", "setting": "no_part", "seed": 50001}, default_scenario)
    assert result["success"], result
    assert result["grasp"]["planned_width_mm"] < 16.0
    assert result["slip_m"] < 0.01 and min(result["contacts"]["at_end"]["squeeze_n"].values()) > 20.0


def test_a_fish_can_wider_than_the_stroke_is_held_across_a_chord_at_the_pads_side_edges(default_scenario):
    # Table 6 tuning, fish can 50001 again, with chords (`planner.chords`, opt-in): its rim (pinched in the
    # pads' last 4 mm, slid on the lift) gives way to a chord 79-84 mm across at the pads' side edges, the
    # can's side in the pads' depth (`antipodal.edge_pairs`). The pads sink in a few mm where they press it.
    scenario = dataclasses.replace(default_scenario, planner=dataclasses.replace(default_scenario.planner, chords=True))
    result = run_stability_trial({"class": "fish_can", "setting": "no_part", "seed": 50001}, scenario)
    assert result["success"], result
    assert 75.0 < result["grasp"]["planned_width_mm"] <= 85.0 and result["slip_m"] < 0.005
    assert min(result["contacts"]["at_end"]["squeeze_n"].values()) > 30.0


def test_a_pear_whose_first_pre_grasp_was_not_reached_is_held_not_swept_off_the_table(default_scenario):
    # Table 6 exploration, pear 53882: the first grasp, from the side 7 cm above the table, stalled short of its
    # pre-grasp, and straight on to the next grasp's the fingers swept the pear off the table (the object is no
    # obstacle to the controller): nine grasps closed on nothing. By way of the observation pose (570b12a) the
    # second grasp held it. The stall was the route running the camera mount 13 mm into the forearm (the
    # station's signed distance), which the self-collision check on the gripper's boxes refuses (cbb57d1):
    # the first grasp planned now is clear and holds. (The way home is `test_supervision`'s.)
    result = run_stability_trial({"class": "pear", "setting": "no_part", "seed": 53882}, default_scenario)
    assert result["success"], result
    assert result["grasp"]["index"] == 0 and result["slip_m"] < 0.01


def test_a_drill_whose_route_ran_the_gripper_into_the_forearm_is_taken_on_a_route_clear_of_it(default_scenario):
    # Table 6 exploration, power drill 65521 (seed 160): the planned route from the observation pose to the
    # first grasp's pre-grasp ran the housing 10 mm into the forearm's wrist end, which the control spheres
    # left uncovered; the arm pressed itself with 8-9 N, stuck 0.6 rad short in wrist 2, and every grasp
    # "stopped in approach". Checked on the gripper's boxes and the links' capsules, that route is refused.
    result = run_stability_trial({"class": "power_drill", "setting": "no_part", "seed": 65521}, default_scenario)
    assert result["success"], result
    assert result["slip_m"] < 0.01 and result["pick_s"] < 12.0


@pytest.fixture(scope="module")
def handover(default_scenario):
    """Seed 3: perception and Algorithm 2 on the rendered frame, then the motion until done."""
    scenario = with_overrides(default_scenario, seed=3, count=6)
    K = intrinsics(scenario)
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    target = objects_in_view(station, labels)[0]
    _, grasp = select_and_plan(segment(rgb, depth, K, X_WC), gaussian_heatmap(tuple(target.centroid), (K.width, K.height)),
                               ParsedCommand("", target.class_name.replace("_", " ")), CatalogDetector(),
                               planner_config(scenario))
    assert grasp.ok, grasp.reason
    motion = build_motion_diagram(scenario, grasp, target=target.name)
    simulator = Simulator(motion.diagram)
    simulator.Initialize()
    context = simulator.get_context()
    sup_context = motion.supervisor.GetMyContextFromRoot(context)
    while context.get_time() < 25.0 and motion.supervisor.state(sup_context).phase not in ("done", "failed"):
        simulator.AdvanceTo(context.get_time() + 0.1)
    return motion, context, target


def test_a_whole_handover_ends_with_the_object_in_the_persons_hand(handover):
    motion, context, target = handover
    state = motion.supervisor.state(motion.supervisor.GetMyContextFromRoot(context))
    assert state.phase == "done", state.reason
    plant = motion.station.plant
    body = plant.GetBodyByName("body", plant.GetModelInstanceByName(target.name))
    X_WO = motion.diagram.GetOutputPort("body_poses").Eval(context)[int(body.index())]
    hand = motion.hand.hand_state(motion.hand.GetMyContextFromRoot(context))
    assert hand.mode == "hold"
    assert np.linalg.norm((motion.hand.model.X_WH(hand) @ hand.X_HO)[:3, 3] - X_WO.translation()) < 0.02
    assert X_WO.translation()[2] > 0.1                                  # held up, not dropped


def test_the_motion_report_of_that_handover(handover):
    motion, context, _ = handover
    report = report_from_loggers(motion, context)
    assert report.joint_limits_held and report.speed_cap_held
    assert report.min_clearance_m["table"] > 0.0 and report.min_clearance_m["person"] > 0.05
    assert 0 < report.pick_s < 8.0 and 0 < report.handover_s < 8.0
    assert set(report.phases_s) >= {"approach", "grasp", "lift", "transport", "present", "release", "retreat"}
    assert report.peak_speed_phase in {"approach", "lift", "transport", "retreat", "done"}     # in free motion
    assert 0.05 < report.peak_torque_ratio <= 1.0 and report.torque_limited_s >= 0.0


def test_the_torque_use_counts_the_time_a_command_sits_at_its_limit():
    from handover_drake.evaluation.motion import _torque_use
    times = np.arange(0.0, 1.0, 0.01)
    torques = np.zeros((6, len(times)))
    torques[5, 20:30] = -28.0                     # wrist 3 at its 28 N m limit for 0.1 s
    torques[0, :] = 75.0                          # the base at half of its 150 N m
    use = _torque_use(torques, np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0]), times)
    assert use == {"peak_torque_ratio": 1.0, "torque_limited_s": 0.1}


def test_a_stability_trial_runs_with_the_scenario_file_it_was_given(tmp_path):
    # `evaluate --protocol stability --scenario FILE` used to run every trial with the shipped scenario.
    from handover_drake.evaluation.stability_protocol import _trial_in_worker, trial_specs

    path = tmp_path / "soft.yaml"
    path.write_text("gripper:\n  force_limit_n: 30.0\n")
    assert all("scenario" not in spec for spec in trial_specs(1, ("cup",)))      # default runs' logs unchanged
    spec = trial_specs(1, ("cup",), scenario=str(path))[0]
    assert spec["scenario"] == str(path)
    result = _trial_in_worker(spec)
    assert result["grip_force_n"] == 30.0
    assert max(result["contacts"]["at_close"]["squeeze_n"].values()) < 35.0


def test_a_clamp_beside_a_tall_neighbour_is_reached_and_lifted_not_held_off_by_the_wrists_avoidance(
        default_scenario):
    # e2e exploration 170916/1: a large clamp beside a tall neighbour, its handles the person's. Straight down
    # onto it the wrist's spheres ended inside the neighbour's obstacle spheres: the controller's avoidance held
    # the arm 0.8-2.2 cm short of four grasps (nothing touched), and the episode ran out of time. The planner now
    # puts a grasp whose arm keeps clear of them first: reached, closed and lifted.
    from handover_drake.settings import supervisor_config

    scenario = with_overrides(default_scenario, seed=170916)
    K = intrinsics(scenario)
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    target = next(o for o in objects_in_view(station, labels) if o.class_name == "large_clamp")
    _, grasp = select_and_plan(segment(rgb, depth, K, X_WC), gaussian_heatmap(tuple(target.centroid), (K.width, K.height)),
                               ParsedCommand("", "large clamp", "handles", "human"), CatalogDetector(),
                               planner_config(scenario))
    assert grasp.ok, grasp.reason
    motion = build_motion_diagram(scenario, grasp, supervisor=supervisor_config(scenario, stop_after="lift"))
    simulator = Simulator(motion.diagram)
    simulator.Initialize()
    context = simulator.get_context()
    sup_context = motion.supervisor.GetMyContextFromRoot(context)
    phases = set()
    while context.get_time() < 20.0 and motion.supervisor.state(sup_context).phase not in ("failed", "retreat"):
        simulator.AdvanceTo(context.get_time() + 0.1)
        state = motion.supervisor.state(sup_context)
        phases.add(state.phase)
        if state.phase == "lift" and context.get_time() > state.since_s + 1.5:
            break
    assert not [note for note in state.notes if "blocked" in note], state.notes
    assert state.phase == "lift" and state.grasp_index == 0, (state.phase, state.reason, state.notes)
    assert state.grasp_width_m > 0.01                 # the clamp between the pads
