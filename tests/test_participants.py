"""Simulated participants and the SimulatedUser system; the gaze protocols on tiny runs."""

import dataclasses

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from handover_drake.evaluation.gaze_protocol import (
    gaze_markdown,
    margin_markdown,
    run_gaze_protocol,
    run_margin_protocol,
)
from handover_drake.perception.gaze import GazeSmoother, MonitorGeometry
from handover_drake.person.participants import FixationTargets, GazeSimulator, ParticipantProfile
from handover_drake.systems.gaze_heatmap import GazeHeatmap
from handover_drake.systems.simulated_user import SimulatedUser

MONITOR = MonitorGeometry.from_lists([-0.2, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, 0.0, 0.3])
HEAD = np.array([0.0, -0.6, 0.2])
SIZE = (640, 480)
PERFECT = ParticipantProfile("perfect", gaze_error_deg=0.0, head_error_deg=0.0, head_follow=1.0,
                             head_sway_m=0.0, fixation_jitter_px=0.0, glance_rate_hz=0.0)


def square(u0, v0, size):
    u, v = np.meshgrid(np.arange(u0, u0 + size), np.arange(v0, v0 + size))
    return np.column_stack([u.ravel(), v.ravel()])


TARGETS = FixationTargets(square(400, 100, 40), None, np.array([[100.0, 400.0]]))


def final_pixel(profile, seed=0, frames=90, feedback=True):
    sim = GazeSimulator(profile, MONITOR, SIZE, HEAD, TARGETS, seed=seed, max_frames=frames)
    smoother = GazeSmoother(MONITOR, SIZE, 0.3)
    state, aim = smoother.initial_state(), sim.initial_aim()
    for k in range(frames):
        direction, head = sim.frame(k, aim)
        state, _ = smoother.step(state, head, direction)
        if feedback:
            aim = sim.correct_aim(aim, k, smoother.pixel(state))
    return smoother.pixel(state)


def inside_target(pixel):
    return 400 <= pixel[0] < 440 and 100 <= pixel[1] < 140


def test_a_perfect_participant_lands_on_the_target():
    assert all(inside_target(final_pixel(PERFECT, seed)) for seed in range(5))


def test_errors_grow_with_the_angular_noise_and_feedback_shrinks_them():
    def mean_error(profile, feedback):
        return np.mean([np.linalg.norm(final_pixel(profile, seed, feedback=feedback) - (419.5, 119.5))
                        for seed in range(12)])
    noisy = dataclasses.replace(PERFECT, gaze_error_deg=5.0, bias_share=0.8)
    assert mean_error(noisy, False) > mean_error(dataclasses.replace(PERFECT, gaze_error_deg=1.0), False) + 20
    assert mean_error(noisy, True) < 0.7 * mean_error(noisy, False)


def test_same_seed_same_gaze_stream():
    a = GazeSimulator(ParticipantProfile("p"), MONITOR, SIZE, HEAD, TARGETS, seed=5, max_frames=30)
    b = GazeSimulator(ParticipantProfile("p"), MONITOR, SIZE, HEAD, TARGETS, seed=5, max_frames=30)
    assert all(np.array_equal(a.frame(k)[0], b.frame(k)[0]) for k in (0, 7, 29))


def test_an_invisible_target_is_refused():
    with pytest.raises(ValueError, match="not visible"):
        GazeSimulator(PERFECT, MONITOR, SIZE, HEAD, FixationTargets(np.zeros((0, 2)), None, np.zeros((0, 2))))


def test_simulated_user_drives_the_gaze_heatmap_in_a_diagram():
    builder = DiagramBuilder()
    user = builder.AddSystem(SimulatedUser(GazeSimulator(PERFECT, MONITOR, SIZE, HEAD, TARGETS, max_frames=120),
                                           utterance="hand me the mug", speak_done_s=1.0))
    heatmap = builder.AddSystem(GazeHeatmap(GazeSmoother(MONITOR, SIZE, 0.3)))
    builder.Connect(user.GetOutputPort("gaze_direction"), heatmap.GetInputPort("gaze_direction"))
    builder.Connect(user.GetOutputPort("head_position"), heatmap.GetInputPort("head_position"))
    builder.Connect(heatmap.GetOutputPort("pixel_of_interest"), user.GetInputPort("displayed_gaze"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    assert user.GetOutputPort("utterance").Eval(user.GetMyContextFromRoot(context)) == ""
    simulator.AdvanceTo(2.0)
    assert inside_target(heatmap.GetOutputPort("pixel_of_interest").Eval(heatmap.GetMyContextFromRoot(context)))
    assert user.GetOutputPort("utterance").Eval(user.GetMyContextFromRoot(context)) == "hand me the mug"


def test_gaze_protocol_reports_table_1_fields(default_scenario):
    report, example = run_gaze_protocol(default_scenario, scenes=2, seed=1, progress=False)
    assert report["overall"]["trials"] == 2 * 2 * 3
    assert set(report["participants"]) == {"participant_1", "participant_2", "participant_3"}
    assert 0.0 <= report["overall"]["sr"] <= 100.0 and 0.0 <= report["overall"]["iou"] <= 100.0
    assert "| **overall** |" in gaze_markdown(report)
    exact, _ = run_gaze_protocol(default_scenario, scenes=2, seed=1, noise_deg=0.0, progress=False)
    awful, _ = run_gaze_protocol(default_scenario, scenes=2, seed=1, noise_deg=25.0, progress=False)
    assert exact["overall"]["mse_px"] < awful["overall"]["mse_px"]


def test_margin_protocol_needs_wider_gaps_when_gaze_is_worse(default_scenario):
    sizes = ("small", "large")
    sharp = run_margin_protocol(default_scenario, trials_per_gap=2, noise_deg=0.0, progress=False, sizes=sizes)
    blurred = run_margin_protocol(default_scenario, trials_per_gap=2, noise_deg=30.0, progress=False, sizes=sizes)
    assert set(sharp["min_gap_cm"]) == set(sizes)
    assert sharp["min_gap_cm"]["large"] is not None and sharp["min_gap_cm"]["large"] < 2.0
    assert all(blurred["min_gap_cm"][size] is None or blurred["min_gap_cm"][size] > sharp["min_gap_cm"][size]
               for size in ("small", "large"))
    assert "| small |" in margin_markdown(sharp)
