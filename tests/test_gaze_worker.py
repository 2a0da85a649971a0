"""The gaze estimator in a process of its own: the same estimates as in-process, a child that cannot start
says why, one that dies leaves the last ray held and the reason."""

import dataclasses
import os
import signal

import numpy as np
import pytest
from conftest import wait_for
from face_video import turned_face
from skimage import data

from handover_drake.perception.face_gaze import GazeEstimate
from handover_drake.perception.gaze_worker import GazeWorkerError, ProcessGazeCore

HEAD = np.array([0.0, -0.6, 0.15])


class ColourCore:
    """A stand-in core: a frame's mean colour as its gaze direction (no frame: straight ahead)."""

    def estimate(self, rgb):
        if rgb is None:
            return GazeEstimate(False, np.array([0.0, 1.0, 0.0]), HEAD.copy(), reason="no face in the frame")
        colour = np.asarray(rgb, float).reshape(-1, 3).mean(axis=0)
        return GazeEstimate(True, colour / np.linalg.norm(colour), HEAD.copy())

    def close(self):
        pass


def colour_core():
    return ColourCore()


class MarkingCore(ColourCore):
    """A stand-in core that leaves a file behind when it is released."""

    def __init__(self, path):
        self.path = path

    def close(self):
        with open(self.path, "w") as marker:
            marker.write("released")


@dataclasses.dataclass(frozen=True)
class MarkingRecipe:
    path: str

    def __call__(self):
        return MarkingCore(self.path)


def no_estimator():
    raise ImportError("No module named 'mediapipe'")


def frame(r, g, b):
    return np.tile(np.array([r, g, b], np.uint8), (48, 64, 1))


def test_a_frame_goes_to_the_worker_process_and_its_estimate_comes_back():
    core = ProcessGazeCore(colour_core)
    try:
        assert core.estimate(None).face_found is False
        estimate = core.estimate(frame(30, 40, 0))
        assert estimate.face_found and core.alive
        np.testing.assert_allclose(estimate.gaze_direction, [0.6, 0.8, 0.0])
        np.testing.assert_allclose(estimate.head_position, HEAD)
        assert core.worker.pid != os.getpid()
    finally:
        core.close()
    assert core.worker.exited


def test_a_closed_worker_releases_what_it_built_and_exits_cleanly(tmp_path):
    marker = tmp_path / "released"
    core = ProcessGazeCore(MarkingRecipe(str(marker)))
    assert core.estimate(frame(0, 0, 9)).face_found
    core.close()
    assert core.worker.exited and core.worker._process.returncode == 0
    assert marker.read_text() == "released"          # the child's own exit skips only the interpreter's teardown


def test_a_worker_that_cannot_build_its_estimator_says_why():
    core = ProcessGazeCore(no_estimator)
    with pytest.raises(GazeWorkerError, match="could not start its estimator: ImportError: No module named 'mediapipe'"):
        core.estimate(None)
    core.close()


def test_a_worker_that_dies_leaves_the_last_ray_held_and_says_why(capsys):
    core = ProcessGazeCore(colour_core)
    try:
        last = core.estimate(frame(0, 30, 40))
        os.kill(core.worker.pid, signal.SIGKILL)
        wait_for(lambda: core.worker.exited)
        held = [core.estimate(frame(50, 0, 0)) for _ in range(3)]
    finally:
        core.close()
    assert not core.alive
    for estimate in held:
        assert estimate.face_found is False
        np.testing.assert_allclose(estimate.gaze_direction, last.gaze_direction)
        assert "gaze worker process" in estimate.reason
    assert capsys.readouterr().err.count("the gaze holds its last ray") == 1     # said once, not every frame


def test_the_worker_process_gives_the_in_process_estimates_frame_by_frame(default_scenario):
    from handover_drake.live import GazeRecipe

    face = data.astronaut()
    frames = [turned_face(face, angle) for angle in (-15.0, -5.0, 0.0, 8.0, 15.0)] + [None]
    recipe = GazeRecipe(default_scenario)
    here, there = recipe(), ProcessGazeCore(recipe)
    try:
        pairs = [(here.estimate(f), there.estimate(f)) for f in frames]
    finally:
        here.close()
        there.close()
    assert sum(a.face_found for a, _ in pairs) == 5
    for a, b in pairs:
        assert a.face_found == b.face_found
        np.testing.assert_allclose(b.gaze_direction, a.gaze_direction, atol=1e-9)
    yaws = [np.degrees(np.arctan2(b.gaze_direction[0], b.gaze_direction[1])) for _, b in pairs[:5]]
    assert yaws[0] * yaws[-1] < 0                    # the face turned one way, then the other


def test_the_asynchronous_estimator_on_a_worker_process_outputs_its_estimate_through_its_port():
    import time

    from pydrake.systems.analysis import Simulator
    from pydrake.systems.sensors import ImageRgba8U

    from handover_drake.systems.gaze_estimator import GazeEstimator

    core = ProcessGazeCore(colour_core)
    system = GazeEstimator(core, period_s=0.1, asynchronous=True)
    context = system.CreateDefaultContext()
    image = ImageRgba8U(8, 8)
    image.mutable_data[:, :, :3] = (30, 40, 0)
    system.get_input_port(0).FixValue(context, image)
    simulator = Simulator(system, context)
    try:
        for _ in range(1000):                       # the worker's answer is picked up at a later tick
            simulator.AdvanceTo(context.get_time() + 0.1)
            if system.GetOutputPort("face_found").Eval(context)[0] == 1.0:
                break
            time.sleep(0.01)
        np.testing.assert_allclose(system.GetOutputPort("gaze_direction").Eval(context), [0.6, 0.8, 0.0])
    finally:
        system.close()
        core.close()


class FailingOnRedCore(ColourCore):
    """Raises on a frame that is mostly red."""

    def estimate(self, rgb):
        if rgb is not None and np.asarray(rgb)[..., 0].mean() > 100:
            raise ValueError("a red frame")
        return super().estimate(rgb)


def failing_on_red():
    return FailingOnRedCore()


def test_a_frame_whose_estimate_fails_is_no_face_and_the_next_is_estimated(capsys):
    core = ProcessGazeCore(failing_on_red)
    try:
        first = core.estimate(frame(30, 40, 0))
        failed = [core.estimate(frame(200, 0, 0)) for _ in range(2)]
        after = core.estimate(frame(0, 30, 40))
    finally:
        core.close()
    for estimate in failed:
        assert estimate.face_found is False and "failed" in estimate.reason
        np.testing.assert_allclose(estimate.gaze_direction, first.gaze_direction)
    assert after.face_found
    np.testing.assert_allclose(after.gaze_direction, [0.0, 0.6, 0.8])
    assert capsys.readouterr().err.count("ValueError: a red frame") == 1
