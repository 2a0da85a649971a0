"""The monitor page's pictures made in a process of its own: the wrist camera rendered and the page's picture
drawn and encoded beside the simulation, not in its interpreter.

A live handover's page rendered the wrist camera's picture (23 ms median on this machine's software
renderer, every 0.1 s while the arm moves), drew it and encoded it in the simulation's step: a quarter of the
live Diagram's time. `PictureMaker` (built in the child from a `PictureRecipe`: the scenario) holds a station
of its own, never stepped: each `PictureRequest` carries the plant's positions, and its camera renders what
the simulation's would from them (the same scene, bodies and camera), then `images.summary_image` draws the
heatmap, candidates, grasp and caption on it and the JPEG goes back. `ProcessPictures` is the parent's side:
a request goes from a worker thread of its own, which hands the JPEG to the page's sink, so the simulation
only reads its ports and sends.

A worker that cannot start, dies or hangs leaves the pictures to the simulation's step again (said once on
stderr): the page keeps its pictures, the robot is never left with a crashed Diagram.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from handover_drake.images import jpeg, summary_image
from handover_drake.scenario import Scenario
from handover_drake.worker_process import WorkerError, WorkerProcess

START_TIMEOUT_S = 120.0      # the child imports Drake and builds the scenario's station
PICTURE_TIMEOUT_S = 5.0      # a picture not back by then: the worker is taken as hung and stopped
STILL_Q = 1e-6               # no position moved more than this (m, rad, quaternion): the last rendering


@dataclass(frozen=True)
class PictureRequest:
    """What one picture shows: the plant's positions (the bodies the camera sees, the camera with them), the
    heatmap (`images.heat_level`), the selection, the grasp, the caption's lines and the gaze point."""

    positions: np.ndarray
    heatmap: np.ndarray | None
    selection: object
    grasp: object
    caption: list
    gaze_pixel: np.ndarray | None


class PictureMaker:
    """The child's side: a station of its own posed from each request's positions, its camera's picture drawn
    and encoded (`picture`). The picture is rendered again only once a position has moved (`STILL_Q`)."""

    def __init__(self, scenario: Scenario):
        from handover_drake.settings import intrinsics
        from handover_drake.station import build_station

        self._station = build_station(scenario)
        self._context = self._station.diagram.CreateDefaultContext()
        self._plant_context = self._station.plant.GetMyMutableContextFromRoot(self._context)
        self._K = intrinsics(scenario)
        self._last: tuple = (None, None, None)         # (positions, rgb, X_WC)
        self.renders = 0

    def _camera(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        last, rgb, X_WC = self._last
        if last is not None and len(last) == len(positions) and np.abs(positions - last).max() < STILL_Q:
            return rgb, X_WC
        self._station.plant.SetPositions(self._plant_context, positions)
        diagram = self._station.diagram
        rgb = np.array(diagram.GetOutputPort("camera.rgb_image").Eval(self._context).data[:, :, :3])
        X_WC = diagram.GetOutputPort("camera.X_WC").Eval(self._context).GetAsMatrix4()
        self._last = (np.array(positions, float), rgb, X_WC)
        self.renders += 1
        return rgb, X_WC

    def picture(self, request: PictureRequest) -> bytes | None:
        rgb, X_WC = self._camera(np.asarray(request.positions, float))
        return jpeg(summary_image(rgb, request.heatmap, request.selection, request.grasp, X_WC, self._K,
                                  request.caption, request.gaze_pixel))


@dataclass(frozen=True)
class PictureRecipe:
    """What the picture worker builds its `PictureMaker` from, picklable: the scenario."""

    scenario: Scenario

    def __call__(self) -> PictureMaker:
        return PictureMaker(self.scenario)


class ProcessPictures:
    """The parent's side (see the module's docstring): `started()` once the child has built its station,
    `busy` while a picture is on its way, `submit(request, publish)` sends one from the worker thread and calls
    `publish(jpeg)` with it; `usable` is False once the worker has failed (the caller draws in-process)."""

    def __init__(self, recipe, start_timeout_s: float = START_TIMEOUT_S,
                 picture_timeout_s: float = PICTURE_TIMEOUT_S):
        self._worker = WorkerProcess(recipe, "picture", start_timeout_s, picture_timeout_s)
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="monitor-pictures")
        self._job = None
        self._failed = False                            # the worker's failure said (once)
        self.made_s: list[float] = []                   # each picture's wall time from its request to its JPEG

    @property
    def worker(self) -> WorkerProcess:
        return self._worker

    @property
    def usable(self) -> bool:
        return not self._failed

    @property
    def busy(self) -> bool:
        return self._job is not None and not self._job.done()

    def started(self) -> bool:
        """Whether the child has built its station (without waiting); False for good once it could not."""
        if self._failed:
            return False
        try:
            return self._worker.started()
        except WorkerError as error:
            self._fail(f"could not start: {error}")
            return False

    def submit(self, request: PictureRequest, publish) -> None:
        self._job = self._thread.submit(self._make, request, publish)

    def _make(self, request: PictureRequest, publish) -> None:
        start = time.perf_counter()
        reply = self._worker.call(request)
        if reply is None:
            self._fail(self._worker.stopped)
        elif reply[0] == "failed":
            self._fail(f"failed on a picture:\n{reply[1]}")
        elif reply[1] is not None:
            self.made_s.append(time.perf_counter() - start)
            publish(reply[1])

    def _fail(self, why: str) -> None:
        if not self._failed:
            print(f"handover-drake: the monitor's picture worker process {why}; the pictures are drawn in the "
                  "simulation's step", file=sys.stderr)
        self._failed = True

    def close(self) -> None:
        """After the picture on its way: stop the thread and the child."""
        self._thread.shutdown(wait=True)
        self._worker.close()
