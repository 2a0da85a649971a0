"""`MonitorPublisher`: what the person's monitor shows, published to a page at a fixed rate.

A publish-only LeafSystem (no state): every `period_s` it reads the wrist camera's picture, the gaze
heatmap and its point, the selector's candidates and choice, the planner's grasp and predicted hands,
the phase and what was said, draws the monitor picture (`images.summary_image`) and hands it, JPEG, with
a status dict to `sink` (a `monitor.server.MonitorServer`, or anything with `publish_frame(jpeg, frame,
info)` and `publish_status(status)`). It never feeds back into the Diagram. Given the station's
``body_poses``, it renders the camera's picture again only once a body has moved since the last one
(`STILL_M`, `STILL_RAD`): while the robot waits for the person, the picture under the gaze is the same,
and rendering it took 30 ms of every 100 (`bench live`). Given `pictures` (`monitor.picture_worker.ProcessPictures`)
and the station's ``plant.state``, the pictures are rendered and drawn in that worker's process from the
plant's positions once it has started (one on its way at a time: a period that finds it busy publishes
the status only), in the step until then and after the worker has failed; `close()` stops it.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageRgba8U

from handover_drake.images import heat_level, jpeg, summary_image
from handover_drake.messages import GraspResult, ParsedCommand, Selection
from handover_drake.monitor.picture_worker import PictureRequest
from handover_drake.supervision import PHASES
from handover_drake.systems.ports import OptionalInputs

# No body moved farther than this since the last picture: the same picture (the camera's own pose included:
# at 615 px focal length and 0.1-0.6 m, under 0.15 px).
STILL_M, STILL_RAD = 1e-4, 2e-4


class MonitorPublisher(LeafSystem):
    def __init__(self, sink, intrinsics, period_s: float = 0.1, pictures=None, plant_size: tuple[int, int] = (0, 0)):
        """`pictures`: a `ProcessPictures`, with `plant_size` the plant's (positions, velocities)."""
        super().__init__()
        self._sink, self._K, self._pictures = sink, intrinsics, pictures
        self._positions = plant_size[0]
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
        self._plant_state = None if pictures is None else self.DeclareVectorInputPort("plant.state", sum(plant_size))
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

    @property
    def pictures(self):
        """The picture worker (`ProcessPictures`), if it has one."""
        return self._pictures

    def close(self) -> None:
        """Stop the picture worker (after the picture on its way), if there is one."""
        if self._pictures is not None:
            self._pictures.close()

    def _publish(self, context) -> EventStatus:
        start = time.perf_counter()
        selection = self._optional.eval(self._selection, context, None)
        grasp = self._optional.eval(self._grasp, context, None)
        command = self._optional.eval(self._command, context, ParsedCommand("", None))
        phase_index = self._optional.eval(self._phase, context, None)
        phase = None if phase_index is None else str(PHASES[int(phase_index[0])])
        caption = [f'"{command.text}"' if command.text else "say what you want",
                   f"t = {context.get_time():.1f} s   {phase or ''}"]
        shown = (selection if selection is not None and selection.ok else None,
                 grasp if grasp is not None and not grasp.pending else None)
        self._picture(context, *shown, caption)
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

    def _picture(self, context, selection, grasp, caption: list[str]) -> None:
        """The picture to the sink: from the picture worker (none this period while one is on its way), or
        rendered and drawn here."""
        heatmap = self._optional.eval(self._heatmap, context, None)
        pixel = self._optional.eval(self._pixel, context, None)
        info = {"t_sim": round(context.get_time(), 3)}
        pictures = self._pictures
        if pictures is not None and pictures.usable and pictures.started():
            if not pictures.busy:
                self._frames += 1
                frame, sink = self._frames, self._sink
                positions = np.array(self._plant_state.Eval(context)[:self._positions])
                pictures.submit(PictureRequest(positions, heat_level(heatmap), selection, grasp, caption, pixel),
                                lambda data: sink.publish_frame(data, frame, info))
            return
        data = jpeg(summary_image(self._camera_picture(context), heatmap, selection, grasp,
                                  self._X_WC.Eval(context).GetAsMatrix4(), self._K, caption, pixel))
        self._frames += 1
        if data is not None:
            self._sink.publish_frame(data, self._frames, info)
