"""`FaceCamera`: the webcam that watches the person's face, or a video of it, as Drake images.

A thin latching shell over a `FrameSource` (OpenCV `VideoCapture` on a camera index or a file): at the
camera's rate it takes the next frame into its state and puts it on ``face_image`` (`ImageRgba8U`).
``camera_lost`` is 1 once a camera stops giving frames (the handover then stops, the arm held); a video
file that has ended is not lost: ``face_image`` goes empty and the gaze estimator holds its last
estimate, as it does for a frame with no face. A file's frames are taken one a tick, so a simulation
faster than realtime plays the video as fast as it runs (a live camera: pace the simulator to the wall
clock, `Simulator.set_target_realtime_rate(1)`).
"""

from __future__ import annotations

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageRgba8U


def rgba_image(rgb: np.ndarray | None) -> ImageRgba8U:
    """An H x W x 3 uint8 RGB array as a Drake RGBA image (None: an empty image)."""
    if rgb is None:
        return ImageRgba8U()
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"a face frame is H x W x 3 RGB, got shape {rgb.shape}")
    image = ImageRgba8U(rgb.shape[1], rgb.shape[0])
    # In place, in OpenCV (0.05 ms a 512 x 512 frame; numpy's two strided writes took 2.3, in the simulation's step)
    cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2RGBA, dst=image.mutable_data)
    return image


class FrameSource:
    """Frames from OpenCV: a camera index (``live``: a device that stops giving frames is lost) or a
    video file (it ends). ``frames``: any iterable of RGB arrays instead (tests, a recording in memory)."""

    def __init__(self, source: int | str | None = None, frames=None, rate_hz: float | None = None):
        self.is_camera = isinstance(source, int)
        self._capture, self._frames = None, None
        if frames is not None:
            self._frames = iter(frames)
            self.rate_hz = rate_hz or 30.0
            self.name = "frames in memory"
            return

        self._capture = cv2.VideoCapture(source)
        if not self._capture.isOpened():
            kind = "camera" if self.is_camera else "video file"
            raise FileNotFoundError(f"cannot open the face {kind} {source!r}"
                                    + (" (is a webcam attached? `ls /dev/video*`)" if self.is_camera else ""))
        fps = self._capture.get(cv2.CAP_PROP_FPS)
        self.rate_hz = rate_hz or (fps if fps and 1.0 <= fps <= 240.0 else 30.0)
        self.name = f"camera {source}" if self.is_camera else str(source)

    def read(self) -> np.ndarray | None:
        """The next RGB frame, or None (the file ended, or the camera gave nothing)."""
        if self._frames is not None:
            return next(self._frames, None)
        if self._capture is None:
            return None
        ok, bgr = self._capture.read()
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB) if ok and bgr is not None else None

    def close(self) -> None:
        if self._capture is not None:
            self._capture.release()
            self._capture = None


class FaceCamera(LeafSystem):
    """``face_image`` (the latest frame; empty before the first and after a file's end), ``camera_lost``
    (1 after `lost_after_frames` ticks in a row without a frame from a camera) and ``frame_index``
    (frames taken so far)."""

    def __init__(self, source: FrameSource, lost_after_frames: int = 15):
        super().__init__()
        self._source, self._lost_after = source, lost_after_frames
        self._image = self.DeclareAbstractState(AbstractValue.Make(ImageRgba8U()))
        # [frames taken, ticks in a row without one, lost]
        self._counts = self.DeclareDiscreteState(np.zeros(3))
        self.DeclarePeriodicUnrestrictedUpdateEvent(1.0 / source.rate_hz, 0.0, self._step)
        self.DeclareAbstractOutputPort("face_image", lambda: AbstractValue.Make(ImageRgba8U()),
                                       lambda c, o: o.set_value(c.get_abstract_state(self._image).get_value()),
                                       prerequisites_of_calc={self.abstract_state_ticket(self._image)})
        self.DeclareVectorOutputPort("camera_lost", 1, lambda c, o: o.SetFromVector(self._value(c)[2:3]),
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("frame_index", 1, lambda c, o: o.SetFromVector(self._value(c)[0:1]),
                                     prerequisites_of_calc={self.xd_ticket()})

    @property
    def source(self) -> FrameSource:
        return self._source

    def _value(self, context) -> np.ndarray:
        return context.get_discrete_state(self._counts).get_value()

    def _step(self, context, state) -> None:
        taken, missed, lost = self._value(context)
        rgb = None if lost else self._source.read()
        if rgb is not None:
            taken, missed = taken + 1, 0
        else:
            missed += 1
            lost = float(lost or (self._source.is_camera and missed >= self._lost_after))
        state.get_mutable_abstract_state(int(self._image)).set_value(rgba_image(rgb))
        state.get_mutable_discrete_state(int(self._counts)).SetFromVector([taken, missed, lost])
