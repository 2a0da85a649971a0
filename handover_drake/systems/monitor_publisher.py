"""`MonitorPublisher`: what the person's monitor shows, published to a page at a fixed rate.

A publish-only LeafSystem (no state): every `period_s` it reads the wrist camera's picture, the gaze
heatmap and its point, the selector's candidates and choice, the planner's grasp and predicted hands,
the phase and what was said, draws the monitor picture (`images.summary_image`) and hands it, JPEG, with
a status dict to `sink` (a `monitor.server.MonitorServer`, or anything with `publish_frame(jpeg, frame,
info)` and `publish_status(status)`). It never feeds back into the Diagram. Given the station's
``body_poses``, it renders the camera's picture again only once a body has moved since the last one
(`STILL_M`, `STILL_RAD`): while the robot waits for the person, the picture under the gaze is the same,
and rendering it took 30 ms of every 100 (`bench live`).
"""

from __future__ import annotations

import time

import cv2
import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from handover_drake.images import summary_image
from handover_drake.messages import GraspResult, ParsedCommand, Selection
from handover_drake.supervision import PHASES
from handover_drake.systems.ports import OptionalInputs

JPEG_QUALITY = 80
# No body moved farther than this since the last picture: the same picture (the camera's own pose included:
# at 615 px focal length and 0.1-0.6 m, under 0.15 px).
STILL_M, STILL_RAD = 1e-4, 2e-4


class MonitorPublisher(LeafSystem):
    def __init__(self, sink, intrinsics, period_s: float = 0.1):
        super().__init__()
        self._sink, self._K = sink, intrinsics
        self._optional = OptionalInputs()
        self._frames = 0
        self.publish_s: list[float] = []                 # wall time of each publish (draw + encode + hand over)
        self._rgb = self.DeclareAbstractInputPort("rgb_image", AbstractValue.Make(ImageRgba8U()))
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._heatmap = self.DeclareAbstractInputPort("heatmap", AbstractValue.Make(np.zeros((1, 1))))
        self._pixel = self.DeclareVectorInputPort("pixel_of_interest", 2)
        self._selection = self.DeclareAbstractInputPort("selection", AbstractValue.Make(Selection(False, "")))
        self._grasp = self.DeclareAbstractInputPort("grasp", AbstractValue.Make(GraspResult(False, "", pending=True)))
        self._phase = self.DeclareVectorInputPort("phase", 1)
        self._command = self.DeclareAbstractInputPort("command", AbstractValue.Make(ParsedCommand("", None)))
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._last_picture: tuple = (None, None)         # (the bodies' poses (N, 4, 4) it was rendered at, rgb)
        self.renders = 0
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._publish)

    def _camera_picture(self, context) -> np.ndarray:
        """The wrist camera's picture: rendered, or the last one while no body has moved since it."""
        poses = self._optional.eval(self._poses, context, None)
        if poses is None:
            self.renders += 1
            return self._rgb.Eval(context).data[:, :, :3]
        X = np.array([pose.GetAsMatrix4() for pose in poses])
        last, rgb = self._last_picture
        if last is not None and len(last) == len(X) and np.abs(X[:, :3, 3] - last[:, :3, 3]).max() < STILL_M \
                and np.abs(X[:, :3, :3] - last[:, :3, :3]).max() < STILL_RAD:
            return rgb
        rgb = np.array(self._rgb.Eval(context).data[:, :, :3])
        self._last_picture = (X, rgb)
        self.renders += 1
        return rgb

    def _publish(self, context) -> EventStatus:
        start = time.perf_counter()
        rgb = self._camera_picture(context)
        selection = self._optional.eval(self._selection, context, None)
        grasp = self._optional.eval(self._grasp, context, None)
        command = self._optional.eval(self._command, context, ParsedCommand("", None))
        heatmap = self._optional.eval(self._heatmap, context, None)
        pixel = self._optional.eval(self._pixel, context, None)
        phase_index = self._optional.eval(self._phase, context, None)
        phase = None if phase_index is None else str(PHASES[int(phase_index[0])])
        caption = [f'"{command.text}"' if command.text else "say what you want",
                   f"t = {context.get_time():.1f} s   {phase or ''}"]
        picture = summary_image(rgb, heatmap, selection if selection is not None and selection.ok else None,
                                grasp if grasp is not None and not grasp.pending else None,
                                self._X_WC.Eval(context).GetAsMatrix4(), self._K, caption, pixel)
        ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY,
                                                                                  JPEG_QUALITY])
        self._frames += 1
        if ok:
            self._sink.publish_frame(jpeg.tobytes(), self._frames, {"t_sim": round(context.get_time(), 3)})
        stages = {}
        if selection is not None and selection.compute_s:
            stages["selection_s"] = round(selection.compute_s, 3)
        if grasp is not None and not grasp.pending and grasp.timing_s:
            stages["grasp_s"] = round(grasp.timing_s.get("total_s", 0.0), 3)
        self._sink.publish_status({
            "phase": phase, "command": command.text, "t_sim": round(context.get_time(), 1),
            "object": None if selection is None else selection.object_label,
            "part": None if selection is None else selection.part,
            "holder": None if selection is None else selection.holder,
            "reason": None if selection is None else selection.reason, "stages_s": stages})
        self.publish_s.append(time.perf_counter() - start)
        return EventStatus.Succeeded()
