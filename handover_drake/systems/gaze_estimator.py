"""`GazeEstimator`: a face camera's image in, the gaze ray in the monitor frame out."""

from __future__ import annotations

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from handover_drake.perception.face_gaze import GazeEstimatorCore


class GazeEstimator(LeafSystem):
    """Runs the face gaze core on `face_image` at the camera's frame rate (30 Hz default).

    Outputs ``gaze_direction`` (unit, monitor frame), ``head_position`` (the
    calibrated head) and ``face_found`` (0 when the latest frame had no face; the
    gaze output then holds the last estimate).

    ``asynchronous``: each tick hands the newest frame to a worker thread (when it is free) and
    outputs the latest finished estimate, as a camera pipeline beside the robot's would: MediaPipe
    runs outside the GIL, so a live run at realtime keeps the face camera's rate on the second core.
    Results then depend on the wall clock; the default (synchronous) is repeatable.
    """

    def __init__(self, core: GazeEstimatorCore, period_s: float = 1.0 / 30.0, asynchronous: bool = False):
        super().__init__()
        self._core = core
        self._worker = None
        if asynchronous:
            from concurrent.futures import ThreadPoolExecutor
            self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="gaze")
        self._job = None
        self._latest = None
        self._image = self.DeclareAbstractInputPort("face_image", AbstractValue.Make(ImageRgba8U()))
        first = core.estimate(None)
        self._state = self.DeclareDiscreteState(np.concatenate([first.gaze_direction, first.head_position, [0.0]]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._step)
        tickets = {self.xd_ticket()}
        self.DeclareVectorOutputPort("gaze_direction", 3, lambda c, o: o.SetFromVector(self._value(c)[:3]),
                                     prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("head_position", 3, lambda c, o: o.SetFromVector(self._value(c)[3:6]),
                                     prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("face_found", 1, lambda c, o: o.SetFromVector(self._value(c)[6:]),
                                     prerequisites_of_calc=tickets)

    def _value(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _step(self, context, discrete_state) -> None:
        image = self._image.Eval(context)
        rgb = image.data[:, :, :3] if image.width() > 0 and image.height() > 0 else None
        if self._worker is None:
            estimate = self._core.estimate(rgb)
        else:
            if self._job is not None and self._job.done():
                self._latest, self._job = self._job.result(), None
            if self._job is None and rgb is not None:
                # the frame's own copy, by OpenCV (0.4 ms; numpy's copy of the RGBA view took 2.6)
                self._job = self._worker.submit(self._core.estimate, cv2.cvtColor(image.data, cv2.COLOR_RGBA2RGB))
            if self._latest is None:
                return
            estimate = self._latest
        discrete_state.get_mutable_vector(self._state).SetFromVector(
            np.concatenate([estimate.gaze_direction, estimate.head_position, [float(estimate.face_found)]]))

    def close(self) -> None:
        """Stop the worker thread (asynchronous), after its frame."""
        if self._worker is not None:
            self._worker.shutdown(wait=True)
