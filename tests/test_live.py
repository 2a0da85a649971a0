"""A real person in the loop: the face camera and the gaze estimator in the handover Diagram, their words
from a command source, their calibration; the live person and the simulated one share the builder."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import optional_missing
from face_video import turned_face, write_face_video
from pydrake.systems.analysis import Simulator
from pydrake.systems.sensors import ImageRgba8U
from skimage import data

from handover_drake.cli import main
from handover_drake.diagram import build_handover_diagram, request_for_target
from handover_drake.evaluation.live import run_live, selected_instance
from handover_drake.gaze_tracking import make_estimator
from handover_drake.live import make_live_person
from handover_drake.monitor.picture_worker import PictureRecipe, ProcessPictures
from handover_drake.perception.calibration import (
    GazeCalibration,
    fit_calibration,
    offset_rotation,
)
from handover_drake.perception.gaze import MonitorGeometry
from handover_drake.scenario import ObjectPlacement
from handover_drake.systems.command_source import CommandSource
from handover_drake.systems.face_camera import FaceCamera, FrameSource

TURN_DEG = 20.0            # the face turned this far: its gaze lands about 100 px off the monitor's centre


@pytest.fixture(scope="module")
def face_photo():
    return data.astronaut()


@pytest.fixture(scope="module")
def two_bananas(default_scenario):
    """A banana each side of the wrist camera's picture (u about 216 and 426 of 640)."""
    objects = [ObjectPlacement("banana", xy=[0.0, 0.12]), ObjectPlacement("banana", xy=[0.0, -0.12])]
    return dataclasses.replace(default_scenario, objects=objects).validate()


def monitor_centre(scenario) -> np.ndarray:
    m = scenario.monitor
    return np.array(m.bottom_left) + 0.5 * np.array(m.width_vector) + 0.5 * np.array(m.height_vector)


@pytest.fixture(scope="module")
def calibration(default_scenario, face_photo):
    """The person looked at the monitor's centre with their face straight ahead (one target: the offset)."""
    estimator = make_estimator(default_scenario)
    try:
        ray = estimator.estimate(face_photo).gaze_direction
    finally:
        estimator.close()
    return fit_calibration([ray], [monitor_centre(default_scenario)], default_scenario.user.head_position)


def run_until_selected(handover, max_s: float = 8.0):
    simulator = Simulator(handover.diagram)
    simulator.Initialize()
    context = simulator.get_context()
    selector_context = handover.selector.GetMyContextFromRoot(context)
    while context.get_time() < max_s:
        simulator.AdvanceTo(context.get_time() + 0.25)
        selection = handover.selector.first_selection(selector_context)
        if selection.ok:
            return selection, context
    raise AssertionError(f"nothing selected in {max_s} s: {handover.selector.first_selection(selector_context)}")


# --- the person's systems through their ports ----------------------------------------------------------


def test_the_face_camera_puts_each_frame_on_its_port_and_goes_empty_when_a_video_ends_without_being_lost():
    frames = [np.tile(np.array([k * 40, 1, 2], np.uint8), (4, 6, 1)) for k in range(3)]
    frames[1] = np.tile(np.array([2, 1, 40], np.uint8), (4, 6, 1))[:, :, ::-1]      # a view (BGR read as RGB)
    camera = FaceCamera(FrameSource(frames=frames, rate_hz=10.0))
    simulator = Simulator(camera)
    context = simulator.get_mutable_context()
    seen = []
    for k in range(5):
        simulator.AdvanceTo(k * 0.1 + 0.01)
        image = camera.GetOutputPort("face_image").Eval(context)
        seen.append(None if image.width() == 0 else tuple(int(c) for c in image.data[-1, -1]))
        assert camera.GetOutputPort("camera_lost").Eval(context)[0] == 0.0
    assert seen == [(0, 1, 2, 255), (40, 1, 2, 255), (80, 1, 2, 255), None, None]     # RGB, opaque
    assert camera.GetOutputPort("frame_index").Eval(context)[0] == 3.0


def test_a_camera_that_stops_giving_frames_is_reported_lost():
    class DeadCamera(FrameSource):
        def __init__(self):
            super().__init__(frames=[np.zeros((4, 4, 3), np.uint8)], rate_hz=30.0)
            self.is_camera = True

    camera = FaceCamera(DeadCamera(), lost_after_frames=5)
    simulator = Simulator(camera)
    simulator.AdvanceTo(4.5 / 30.0)
    assert camera.GetOutputPort("camera_lost").Eval(simulator.get_context())[0] == 0.0
    simulator.AdvanceTo(6.5 / 30.0)
    assert camera.GetOutputPort("camera_lost").Eval(simulator.get_context())[0] == 1.0


def test_a_missing_face_video_is_a_clear_error():
    with pytest.raises(FileNotFoundError, match="cannot open the face video file"):
        FrameSource("/no/such/face.mp4")


def test_a_missing_face_video_is_named_before_the_gaze_estimator_is_built(default_scenario, monkeypatch):
    built = []
    monkeypatch.setattr("handover_drake.live.GazeRecipe.__call__", lambda recipe: built.append(recipe))
    with pytest.raises(FileNotFoundError, match="cannot open the face video file"):
        make_live_person(default_scenario, "/no/such/face.mp4", command="hand me the mug")
    assert built == []                                  # nothing loaded, nothing left open


def test_the_command_source_says_a_scheduled_text_on_time_and_a_typed_one_when_it_arrives():
    source = CommandSource("hand me the mug", at_s=1.0, period_s=0.05)
    simulator = Simulator(source)
    context = simulator.get_mutable_context()
    simulator.AdvanceTo(0.9)
    assert source.GetOutputPort("utterance").Eval(context) == ""
    assert np.isnan(source.GetOutputPort("said_at").Eval(context)[0])
    simulator.AdvanceTo(1.1)
    assert source.GetOutputPort("utterance").Eval(context) == "hand me the mug"
    assert source.GetOutputPort("said_at").Eval(context)[0] == pytest.approx(1.0)
    source.say("  no, the banana  ")
    source.say("   ")                               # nothing said: ignored
    simulator.AdvanceTo(1.2)
    assert source.GetOutputPort("utterance").Eval(context) == "no, the banana"
    assert source.GetOutputPort("said_at").Eval(context)[0] == pytest.approx(1.1)     # the next check
    with pytest.raises(TypeError):
        source.say(None)


# --- calibration ----------------------------------------------------------------------------------------


def test_calibration_recovers_a_known_gaze_offset_and_head_position_from_nine_targets(default_scenario):
    m = default_scenario.monitor
    monitor = MonitorGeometry.from_lists(m.bottom_left, m.width_vector, m.height_vector)
    head_true = np.array(default_scenario.user.head_position) + [0.03, -0.04, 0.02]
    targets = np.array([monitor.point(l, k) for l in (0.1, 0.5, 0.9) for k in (0.1, 0.5, 0.9)])

    def rays_at(points, noise):
        wanted = (points - head_true) / np.linalg.norm(points - head_true, axis=1, keepdims=True)
        bias = offset_rotation(4.0, -6.0)             # the estimate is off by this rotation: R^T v, undone by R
        return wanted @ bias + np.random.default_rng(0).normal(0.0, noise, wanted.shape)

    exact = fit_calibration(rays_at(targets, 0.0), targets, default_scenario.user.head_position, monitor, (640, 480))
    assert exact.offset_yaw_deg == pytest.approx(4.0, abs=0.2) and exact.offset_pitch_deg == pytest.approx(-6.0, abs=0.2)
    assert np.linalg.norm(np.array(exact.head_position) - head_true) < 0.005
    assert exact.residual_deg < 0.01 and exact.residual_px < 0.2 and exact.targets == 9
    # With 0.1 degree of noise per ray, the gaze points it predicts at other places on the screen are right to
    # a few pixels (a sideways head and a yaw trade nearly one for the other; the points do not care).
    noisy = fit_calibration(rays_at(targets, 0.002), targets, default_scenario.user.head_position, monitor, (640, 480))
    assert noisy.residual_px < 4.0
    others = np.array([monitor.point(l, k) for l in (0.3, 0.7) for k in (0.3, 0.7)])
    check = fit_calibration(rays_at(others, 0.0) @ noisy.rotation.T, others, noisy.head_position, monitor,
                            (640, 480), fit_head=False)
    assert abs(check.offset_yaw_deg) < 0.5 and abs(check.offset_pitch_deg) < 0.5
    unfitted = fit_calibration(rays_at(targets, 0.002), targets, default_scenario.user.head_position, monitor,
                               (640, 480), fit_head=False)
    assert unfitted.residual_px > 2 * noisy.residual_px


def test_a_calibration_file_round_trips_and_a_bad_one_names_its_field(tmp_path):
    path = GazeCalibration((0.01, -0.6, 0.2), 2.5, -30.0, 0.4, 5.0, 9).save(tmp_path / "cal.yaml")
    loaded = GazeCalibration.load(path)
    assert loaded.head_position == (0.01, -0.6, 0.2) and loaded.offset_pitch_deg == -30.0 and loaded.targets == 9
    np.testing.assert_allclose(loaded.apply([0.0, 1.0, 0.0]), offset_rotation(2.5, -30.0) @ [0.0, 1.0, 0.0])
    (tmp_path / "bad.yaml").write_text("head_position: [0, 1]\n")
    with pytest.raises(ValueError, match="head_position must be three numbers"):
        GazeCalibration.load(tmp_path / "bad.yaml")
    with pytest.raises(ValueError, match="three targets or more"):
        fit_calibration([[0.0, 1.0, 0.0]], [[0.0, 0.0, 0.15]], (0.0, -0.6, 0.2), fit_head=True)


# --- the Diagram: the live person and the simulated one, one builder -------------------------------------


@pytest.mark.parametrize("gaze_process", [False, True], ids=["in-process", "its-own-process"])
def test_with_the_gaze_estimator_in_the_loop_the_robot_selects_the_banana_the_face_turned_toward(
        two_bananas, face_photo, calibration, gaze_process):
    frames = [turned_face(face_photo, -TURN_DEG * min(1.0, k / 30.0)) for k in range(150)]   # to the right
    person = make_live_person(two_bananas, frames=frames, command="hand me the banana", calibration=calibration,
                              gaze_process=gaze_process)
    handover = build_handover_diagram(two_bananas, person=person)
    try:
        selection, context = run_until_selected(handover)
    finally:
        person.gaze.close()
    assert handover.request is None and handover.target is None
    assert selected_instance(handover, selection) == "obj1_banana"       # the right one (u about 426)
    assert selection.used_gaze
    pixel = handover.heatmap.GetOutputPort("pixel_of_interest").Eval(handover.heatmap.GetMyContextFromRoot(context))
    assert pixel[0] > 360.0                                                 # right of the centre (320)
    assert handover.diagram.GetSubsystemByName("face_camera") is handover.user.camera
    assert isinstance(handover.user.camera.GetOutputPort("face_image").Eval(
        handover.user.camera.GetMyContextFromRoot(context)), ImageRgba8U)


def test_the_simulated_person_asking_for_the_same_banana_is_wired_by_the_same_builder(two_bananas):
    from handover_drake.person.scene_truth import render_view

    request = request_for_target(render_view(two_bananas), "obj1_banana", two_bananas)
    handover = build_handover_diagram(two_bananas, request)
    selection, _ = run_until_selected(handover)
    assert selected_instance(handover, selection) == "obj1_banana"
    live_names = {"face_camera", "gaze_estimator", "command_source"}
    names = {handover.diagram.GetSystems()[k].get_name() for k in range(len(handover.diagram.GetSystems()))}
    assert "simulated_user" in names and not (live_names & names)
    robot = {"gaze_heatmap", "command_parser", "object_selector", "grasp_planner", "handover_supervisor",
             "rmp_controller", "simulated_hand", "station"}
    assert robot <= names


def test_a_live_person_and_a_request_together_are_refused(two_bananas, face_photo):
    from handover_drake.person.scene_truth import render_view

    request = request_for_target(render_view(two_bananas), "banana", two_bananas)
    person = make_live_person(two_bananas, frames=[face_photo], command="hand me the banana")
    try:
        with pytest.raises(ValueError, match="give `person` or `request`"):
            build_handover_diagram(two_bananas, request, person=person)
    finally:
        person.gaze.close()


# --- the verb ---------------------------------------------------------------------------------------------


def test_live_with_a_face_video_turned_left_hands_over_the_left_banana(tmp_path, two_bananas, face_photo,
                                                                       calibration, capsys):
    video = write_face_video(tmp_path / "face.mp4", face_photo, TURN_DEG, seconds=5.0)
    scenario = tmp_path / "two_bananas.yaml"
    scenario.write_text("objects:\n  - {class_name: banana, xy: [0.0, 0.12]}\n"
                        "  - {class_name: banana, xy: [0.0, -0.12]}\n")
    cal = calibration.save(tmp_path / "calibration.yaml")
    out = tmp_path / "out"
    record = tmp_path / "page"
    code = main(["live", "--scenario", str(scenario), "--face-video", str(video), "--calibration", str(cal),
                 "--command", "hand me the banana", "--out", str(out), "--quiet", "--page-port", "0",
                 "--monitor-record", str(record)])
    result = json.loads((out / "result.json").read_text())
    assert result["selected_instance"] == "obj0_banana"                   # the left one (u about 216)
    assert code == 0 and result["outcome"] == "handed over" and result["in_hand"]
    assert result["command"] == "hand me the banana" and result["gaze"]["frames"] == 150
    assert "selected_correct" not in result and "part_left_free" not in result    # the person's wish: unknown
    assert (out / "summary.png").stat().st_size > 10_000
    assert "obj0_banana" in capsys.readouterr().out
    # The monitor page was kept: every picture at 10 Hz of the run, the last one showing the handover done.
    lines = [json.loads(line) for line in (record / "monitor.jsonl").read_text().splitlines()]
    assert len(lines) == pytest.approx(10 * result["sim_s"], abs=2)
    assert lines[-1]["status"]["phase"] == "done" and lines[-1]["status"]["object"] == "banana"
    assert all((record / "frames" / line["file"]).stat().st_size > 5_000 for line in lines[::20])
    assert main(["live", "--replay", str(record), "--realtime-rate", "0", "--no-wait", "--page-port", "0"]) == 0
    assert f"replaying {len(lines)} pictures" in capsys.readouterr().out


def test_live_names_what_is_wrong_with_its_input(tmp_path, capsys):
    assert main(["live", "--face-video", str(tmp_path / "nope.mp4"), "--command", "hand me the mug"]) == 2
    assert "cannot open the face video file" in capsys.readouterr().err
    (tmp_path / "bad.yaml").write_text("offset_yaw_deg: 3\n")
    video = tmp_path / "v.mp4"
    write_face_video(video, np.zeros((64, 64, 3), np.uint8), 0.0, seconds=0.2)
    assert main(["live", "--face-video", str(video), "--calibration", str(tmp_path / "bad.yaml"),
                 "--command", "hand me the mug"]) == 2
    assert "head_position must be three numbers" in capsys.readouterr().err
    assert main(["live", "--face-video", str(video), "--no-page"]) == 2
    assert "--command TEXT, --speech FILE.wav, --microphone" in capsys.readouterr().err


# --- stopping a live run --------------------------------------------------------------------------------


def test_a_face_camera_lost_before_the_command_stops_the_handover_with_the_arm_where_it_was(two_bananas, face_photo):
    class CameraUnplugged(FrameSource):            # ten frames, then nothing
        def __init__(self):
            super().__init__(frames=[face_photo] * 10, rate_hz=30.0)
            self.is_camera = True

    person = make_live_person(two_bananas, frames=[face_photo], command="hand me the banana")
    person = dataclasses.replace(person, frames=CameraUnplugged())
    handover = build_handover_diagram(two_bananas, person=person)
    simulator = Simulator(handover.diagram)
    try:
        simulator.AdvanceTo(1.5)
    finally:
        person.gaze.close()
    context = simulator.get_context()
    state = handover.supervisor.state(handover.supervisor.GetMyContextFromRoot(context))
    assert state.phase == "failed" and state.reason == "stopped: the face camera was lost"
    q = handover.diagram.GetOutputPort("ur5e.state").Eval(context)[:6]
    np.testing.assert_allclose(q, two_bananas.robot.observation_q, atol=0.01)
    parsed = handover.parser.GetOutputPort("command").Eval(handover.parser.GetMyContextFromRoot(context))
    assert parsed.object is None                     # stopped before the command was said (3 s)


def test_a_picture_worker_given_to_a_live_run_without_a_page_is_closed_with_it(two_bananas, face_photo):
    class CameraUnplugged(FrameSource):            # ten frames, then nothing: the run stops at once
        def __init__(self):
            super().__init__(frames=[face_photo] * 10, rate_hz=30.0)
            self.is_camera = True

    person = make_live_person(two_bananas, frames=[face_photo], command="hand me the banana")
    person = dataclasses.replace(person, frames=CameraUnplugged())
    pictures = ProcessPictures(PictureRecipe(two_bananas))
    result, handover, _ = run_live(two_bananas, person, max_s=2.0, picture_process=pictures)
    assert handover.publisher is None and result.outcome == "stopped: the face camera was lost"
    assert pictures.worker.exited and pictures.worker._process.returncode == 0


def test_a_cancel_on_the_way_to_the_banana_holds_the_arm_where_it_is(two_bananas, face_photo, calibration):
    person = make_live_person(two_bananas, frames=[face_photo] * 300, command="hand me the banana",
                              calibration=calibration, speak_after_s=0.5)
    handover = build_handover_diagram(two_bananas, person=person)
    simulator = Simulator(handover.diagram)
    context = simulator.get_mutable_context()
    sup_context = handover.supervisor.GetMyContextFromRoot(context)
    try:
        while handover.supervisor.state(sup_context).phase != "approach" and context.get_time() < 10.0:
            simulator.AdvanceTo(context.get_time() + 0.1)
        simulator.AdvanceTo(context.get_time() + 0.5)              # moving toward the pre-grasp
        handover.user.stop.request()
        simulator.AdvanceTo(context.get_time() + 0.1)
        X_stopped = handover.arm.grasp_pose(handover.diagram.GetOutputPort("ur5e.state").Eval(context)[:6])
        simulator.AdvanceTo(context.get_time() + 1.5)
    finally:
        person.gaze.close()
    state = handover.supervisor.state(sup_context)
    assert state.phase == "failed" and state.reason == "stopped: cancelled by the person"
    X_later = handover.arm.grasp_pose(handover.diagram.GetOutputPort("ur5e.state").Eval(context)[:6])
    assert np.linalg.norm(X_later[:3, 3] - X_stopped[:3, 3]) < 0.02       # it coasts to a stop, then holds
    v = handover.diagram.GetOutputPort("ur5e.state").Eval(context)[6:]
    assert np.abs(v).max() < 0.02


def test_live_hears_a_spoken_command_and_selects_by_the_face_in_the_video(tmp_path, face_photo, calibration, capsys):
    from pathlib import Path

    from handover_drake.perception.speech import SpeechError, whisper_model_dir

    try:
        whisper_model_dir()
    except SpeechError as error:
        optional_missing(str(error))
    video = write_face_video(tmp_path / "face.mp4", face_photo, TURN_DEG, seconds=5.0)
    scenario = tmp_path / "two_bananas.yaml"
    scenario.write_text("objects:\n  - {class_name: banana, xy: [0.0, 0.12]}\n"
                        "  - {class_name: banana, xy: [0.0, -0.12]}\n")
    out = tmp_path / "out"
    speech = Path(__file__).parent / "data" / "hand_me_the_banana.wav"
    main(["live", "--scenario", str(scenario), "--face-video", str(video), "--calibration",
          str(calibration.save(tmp_path / "calibration.yaml")), "--speech", str(speech), "--no-page",
          "--duration", "6", "--out", str(out), "--quiet"])
    result = json.loads((out / "result.json").read_text())
    assert result["command"].lower().strip(" .") == "please hand me the banana"
    assert result["selected_instance"] == "obj0_banana" and result["grasp_ok"]
    assert 'heard in' in capsys.readouterr().out
    assert main(["live", "--face-video", str(video), "--speech", str(tmp_path / "none.wav")]) == 2
    assert "recording not found" in capsys.readouterr().err


def test_calibrate_on_a_face_video_writes_a_file_live_reads_and_says_when_the_gaze_did_not_follow(
        tmp_path, face_photo, capsys):
    import cv2

    from handover_drake.perception.calibration import target_pixels

    video = tmp_path / "calibration.mp4"            # the face turns toward each of 5 targets, 2.5 s each
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, face_photo.shape[1::-1])
    for u, _ in target_pixels(5, (640, 480)):
        frame = cv2.cvtColor(turned_face(face_photo, -(u - 320) / 320 * TURN_DEG), cv2.COLOR_RGB2BGR)
        for _ in range(75):
            writer.write(frame)
    writer.release()
    out = tmp_path / "me.yaml"
    assert main(["calibrate", "--face-video", str(video), "--targets", "5", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "rays on 5 of 5 targets" in printed.out and "px on the monitor's picture" in printed.out
    fit = GazeCalibration.load(out)
    assert fit.targets == 5 and np.all(np.abs(np.array(fit.head_position) - [0.0, -0.6, 0.2]) <= 0.2 + 1e-9)
    # The photo only turns left and right: the targets above and below cannot be met, and it says so.
    assert fit.residual_deg > 3.0 and "the residual is large" in printed.err
    assert main(["calibrate", "--face-video", str(tmp_path / "none.mp4")]) == 2


def test_a_recording_replays_in_order_at_its_pace_and_a_missing_one_is_named(tmp_path, capsys):
    from handover_drake.monitor.recording import MonitorRecorder, Tee, replay

    recorder = MonitorRecorder(tmp_path / "rec")

    class Seen:
        def __init__(self):
            self.frames, self.statuses = [], []

        def publish_frame(self, jpeg, frame, info=None):
            self.frames.append((frame, jpeg, info))

        def publish_status(self, status):
            self.statuses.append(status)

    live_page = Seen()
    both = Tee(recorder, live_page, None)
    for k in range(1, 4):
        both.publish_status({"phase": "observe" if k < 3 else "approach"})
        both.publish_frame(bytes([k]) * 10, k, {"t_sim": 0.1 * k})
    recorder.close()
    assert [f for f, _, _ in live_page.frames] == [1, 2, 3]
    played, waits = Seen(), []
    assert replay(tmp_path / "rec", played, rate=2.0, sleep=waits.append) == 3
    assert [f for f, _, _ in played.frames] == [1, 2, 3] and played.frames[2][1] == bytes([3]) * 10
    assert played.statuses[2]["phase"] == "approach" and played.statuses[0]["replay"]
    assert waits == pytest.approx([0.05, 0.05])            # 0.1 s apart at twice the pace
    assert main(["live", "--replay", str(tmp_path / "nothing"), "--no-wait"]) == 2
    assert "no monitor recording in" in capsys.readouterr().err


def test_with_confirm_the_robot_waits_for_the_person_and_ask_again_withdraws_the_command(two_bananas, face_photo):
    person = make_live_person(two_bananas, frames=[face_photo] * 400, command="hand me the banana",
                              speak_after_s=0.5, confirm=True)
    handover = build_handover_diagram(two_bananas, person=person)
    simulator = Simulator(handover.diagram)
    context = simulator.get_mutable_context()
    sup_context = handover.supervisor.GetMyContextFromRoot(context)

    def phase():
        return handover.supervisor.state(sup_context).phase

    def planned():
        grasp = handover.planner.GetOutputPort("grasp").Eval(handover.planner.GetMyContextFromRoot(context))
        return grasp.ok

    try:
        while not planned() and context.get_time() < 10.0:
            simulator.AdvanceTo(context.get_time() + 0.25)
        assert planned()
        simulator.AdvanceTo(context.get_time() + 2.0)
        assert phase() == "observe"                      # a plan, and no move without a confirm
        person.confirm.again()                           # ask again: the command goes
        simulator.AdvanceTo(context.get_time() + 0.2)
        assert handover.parser.GetOutputPort("command").Eval(
            handover.parser.GetMyContextFromRoot(context)).object is None
        person.confirm.confirm()                         # nothing said: nothing to confirm
        simulator.AdvanceTo(context.get_time() + 0.5)
        assert phase() == "observe"
        person.command.say("hand me the banana please")
        simulator.AdvanceTo(context.get_time() + 0.3)
        person.confirm.confirm()
        while phase() == "observe" and context.get_time() < 20.0:
            simulator.AdvanceTo(context.get_time() + 0.1)
        assert phase() == "approach"
    finally:
        person.gaze.close()


def test_an_evaluated_episode_keeps_its_monitor_page_when_asked_and_its_record_is_the_same(tmp_path):
    from handover_drake.evaluation.e2e_protocol import run_e2e_episode
    from handover_drake.monitor.recording import read_recording

    spec = {"scene_seed": 70000, "request": 0}
    kept = run_e2e_episode(spec, monitor_dir=str(tmp_path))
    lines = read_recording(tmp_path / "70000_0")
    assert len(lines) == pytest.approx(10 * kept["sim_s"], abs=2) and lines[-1]["status"]["phase"] == kept["phase"]
    plain = run_e2e_episode(spec)
    for field in ("outcome", "sim_s", "grasp", "motion", "attempts"):
        assert kept[field] == plain[field], field             # the page only watches


def test_ctrl_c_during_a_live_run_stops_the_handover_with_the_arm_held_and_the_run_reported(two_bananas, face_photo):
    class InterruptedPage:                       # the person presses Ctrl+C 2 s in (the 20th picture)
        def __init__(self):
            self.frames = 0

        def publish_frame(self, jpeg, frame, info=None):
            self.frames += 1
            if self.frames == 20:
                raise KeyboardInterrupt

        def publish_status(self, status):
            pass

    person = make_live_person(two_bananas, frames=[face_photo] * 300, command="hand me the banana",
                              speak_after_s=0.5)
    result, handover, simulator = run_live(two_bananas, person, monitor=InterruptedPage(), max_s=10.0)
    assert result.phase == "failed" and result.outcome == "stopped: interrupted (Ctrl+C)"
    assert not result.success and result.sim_s < 4.0
    context = simulator.get_context()
    x = handover.diagram.GetOutputPort("ur5e.state").Eval(context)
    state = handover.supervisor.state(handover.supervisor.GetMyContextFromRoot(context))
    # Held where it was when stopped: the set-point is that pose, and the arm is there, coming to rest.
    assert np.linalg.norm(handover.arm.grasp_pose(x[:6])[:3, 3] - state.X_WD[:3, 3]) < 0.02
    assert np.abs(x[6:]).max() < 0.1
