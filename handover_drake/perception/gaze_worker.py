"""The face gaze estimator in a process of its own: MediaPipe's detection and its 478 landmarks turned into
Python objects run beside the simulation, not in its interpreter.

`ProcessGazeCore(recipe)` is a `GazeEstimatorCore` to its caller (`estimate(rgb)`, `close()`): each frame
goes down a pipe to a child process (`worker_process.WorkerProcess`) that built the real core from `recipe`
(a picklable callable, e.g. `live.GazeRecipe`: the scenario, the gaze net's name, the person's calibration)
and comes back as its `GazeEstimate`. The `GazeEstimator` system's asynchronous mode waits on the pipe from
its worker thread, so the simulation's interpreter only copies the frame (a 640 x 480 picture: under a
millisecond); the same frames give the same estimates as the core in-process (the synchronous mode stays
repeatable).

A child that cannot build its core (MediaPipe or the net missing) raises `GazeWorkerError` with its reason
at the first estimate (or `start()`); one that dies or hangs later makes every later estimate "no face"
with the reason, and a frame whose estimate raises is that frame's "no face" (the estimator holds its last
ray, as with a face out of view): the robot is never left with a crashed Diagram.
"""

from __future__ import annotations

import sys

import numpy as np

from handover_drake.perception.face_gaze import GazeEstimate
from handover_drake.worker_process import WorkerError, WorkerProcess

START_TIMEOUT_S = 120.0     # the child imports MediaPipe (and torch for a gaze net) and loads its models
FRAME_TIMEOUT_S = 5.0       # a frame the child has not answered by then: it is taken as hung and stopped


class GazeWorkerError(RuntimeError):
    """The gaze worker process could not build its estimator."""


class ProcessGazeCore:
    """A `GazeEstimatorCore` run in a child process (see the module's docstring). `recipe()` builds the
    real core in the child; `start_timeout_s` bounds its start, `frame_timeout_s` each frame."""

    def __init__(self, recipe, start_timeout_s: float = START_TIMEOUT_S, frame_timeout_s: float = FRAME_TIMEOUT_S):
        self._worker = WorkerProcess(recipe, "estimate", start_timeout_s, frame_timeout_s)
        self._last: GazeEstimate | None = None
        self._failed = False                           # a frame's estimate has failed (said once)
        self._said = False                             # the worker's end said

    @property
    def worker(self) -> WorkerProcess:
        return self._worker

    @property
    def alive(self) -> bool:
        """Whether the child still answers frames."""
        return self._worker.alive

    def start(self) -> None:
        """Wait until the child has built its estimator (the first estimate does, if this is not called);
        GazeWorkerError with the child's reason if it could not."""
        try:
            self._worker.start()
        except WorkerError as error:
            raise GazeWorkerError(f"the gaze worker process could not start its estimator: {error}") from None

    def estimate(self, rgb: np.ndarray | None) -> GazeEstimate:
        self.start()
        reply = self._worker.call(None if rgb is None else np.ascontiguousarray(rgb))
        if reply is None:
            why = f"the gaze worker process {self._worker.stopped}"
            if not self._said:
                print(f"handover-drake: {why}; the gaze holds its last ray", file=sys.stderr)
            self._said = True
            return self._held(why)
        if reply[0] == "ok":
            self._last = reply[1]
            return reply[1]
        if not self._failed:                          # this frame failed; the child goes on with the next
            print(f"handover-drake: a gaze estimate failed, the frame taken as no face:\n{reply[1]}", file=sys.stderr)
        self._failed = True
        return self._held("the gaze estimate of this frame failed")

    def _held(self, why: str) -> GazeEstimate:
        """No face this frame: the last ray held, with why."""
        if self._last is None:
            raise GazeWorkerError(f"the gaze worker process gave no estimate: {why}")
        return GazeEstimate(False, self._last.gaze_direction.copy(), self._last.head_position.copy(), reason=why)

    def close(self) -> None:
        """Stop the child after its frame (it releases MediaPipe's resources)."""
        self._worker.close()
