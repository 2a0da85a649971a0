"""`ObjectSelector`: Algorithm 1 as a Drake system, latched once per request."""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U

from handover_drake.messages import ParsedCommand, Selection
from handover_drake.perception.detector import CatalogDetector
from handover_drake.perception.segmentation import NO_SEGMENTATION, CameraIntrinsics, Segmentation, segment
from handover_drake.perception.selection import LastSeen, select_object
from handover_drake.perception.template_fit import warm_up as warm_up_templates
from handover_drake.systems.ports import OptionalInputs

WAITING = Selection(False, "waiting for a command")


class ObjectSelector(LeafSystem):
    """Segments the frame, detects the named object, picks one by gaze, finds the part.

    Inputs ``rgb_image``, ``depth_image``, ``heatmap``, ``command``, ``X_WC`` and, optionally,
    ``attempt`` (the supervisor's: it asks for a fresh look after a failed grasp); outputs
    ``selection`` and ``segmentation`` (the frame it was made on: its points, table plane and camera
    pose, which the planner plans on). Checks for a new request every `period_s`; a command whose text differs from
    the last one's, or a new attempt, is processed once and the result latched in abstract state
    (never once per simulator step). The first selection stays latched beside the latest.
    """

    def __init__(self, intrinsics: CameraIntrinsics, detector: CatalogDetector | None = None,
                 period_s: float = 0.1, warm_up: bool = True):
        """`warm_up`: build the class templates now, not in the first request for each class."""
        super().__init__()
        if warm_up:
            warm_up_templates()
        self._intrinsics = intrinsics
        self._detector = detector or CatalogDetector()
        self._rgb = self.DeclareAbstractInputPort("rgb_image", AbstractValue.Make(ImageRgba8U()))
        self._depth = self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F()))
        self._heatmap = self.DeclareAbstractInputPort("heatmap", AbstractValue.Make(np.zeros((1, 1))))
        self._command = self.DeclareAbstractInputPort("command", AbstractValue.Make(ParsedCommand("", None)))
        self._X_WC = self.DeclareAbstractInputPort("X_WC", AbstractValue.Make(RigidTransform()))
        self._attempt = self.DeclareVectorInputPort("attempt", 1)
        self._optional = OptionalInputs()
        # ((command text, attempt), latest selection, first selection, the latest selection's segmentation, where
        # the latest look that found the object had it: `LastSeen` or None)
        self._latched = self.DeclareAbstractState(AbstractValue.Make(
            (("", 0), WAITING, WAITING, NO_SEGMENTATION, None)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)
        latched = {self.abstract_state_ticket(self._latched)}
        self.DeclareAbstractOutputPort("selection", lambda: AbstractValue.Make(WAITING), self._calc,
                                       prerequisites_of_calc=latched)
        self.DeclareAbstractOutputPort("segmentation", lambda: AbstractValue.Make(NO_SEGMENTATION),
                                       self._calc_segmentation, prerequisites_of_calc=latched)

    def compute(self, context, last_seen: LastSeen | None = None) -> tuple[Selection, Segmentation]:
        """Algorithm 1 on the current inputs and the frame's segmentation (what the update event latches);
        `last_seen`: where an earlier look at the same request had the object."""
        command = self._command.Eval(context)
        rgb = self._rgb.Eval(context).data[:, :, :3]
        depth = self._depth.Eval(context).data[:, :, 0]
        X_WC = self._X_WC.Eval(context).GetAsMatrix4()
        heatmap = self._heatmap.Eval(context) if self._heatmap.HasValue(context) else None
        if heatmap is not None and heatmap.shape != depth.shape:
            heatmap = None
        start = time.perf_counter()
        segmentation = segment(rgb, depth, self._intrinsics, X_WC)
        selection = select_object(segmentation, heatmap, command, self._detector, last_seen=last_seen)
        return dataclasses.replace(selection, compute_s=time.perf_counter() - start), segmentation

    def first_selection(self, context) -> Selection:
        """The selection made on the first attempt (what the selection protocols judge)."""
        return context.get_abstract_state(self._latched).get_value()[2]

    def _update(self, context, state) -> None:
        command = self._command.Eval(context)
        attempt = int(self._optional.eval(self._attempt, context, [0])[0])
        key, _, first, _, last_seen = context.get_abstract_state(self._latched).get_value()
        if not command.text or (command.text, attempt) == key:
            return
        if command.object is None and not command.text.strip():
            return
        if attempt == 0 or command.text != key[0]:
            last_seen = None
        selection, segmentation = self.compute(context, last_seen)
        selection = dataclasses.replace(selection, attempt=attempt)
        first = selection if attempt == 0 else first
        last_seen = LastSeen.of(selection, segmentation) or last_seen
        state.get_mutable_abstract_state(self._latched).set_value(
            ((command.text, attempt), selection, first, segmentation, last_seen))

    def _calc(self, context, output: AbstractValue) -> None:
        output.set_value(context.get_abstract_state(self._latched).get_value()[1])

    def _calc_segmentation(self, context, output: AbstractValue) -> None:
        output.set_value(context.get_abstract_state(self._latched).get_value()[3])
