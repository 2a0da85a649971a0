"""`GraspPlanner`: Algorithm 2 as a Drake system, latched once per new selection."""

from __future__ import annotations

import dataclasses

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from handover_drake.grasping.kernels import compile_kernels
from handover_drake.grasping.planner import PlannerConfig, plan_grasp
from handover_drake.messages import GraspResult, Selection
from handover_drake.perception.segmentation import NO_SEGMENTATION
from handover_drake.perception.template_fit import warm_up as warm_up_templates

WAITING = GraspResult(False, "waiting for a selection", pending=True)
WAITING_SELECTION = "waiting for a command"


class GraspPlanner(LeafSystem):
    """Inputs ``selection`` and ``segmentation`` (the selector's: the frame the selection was made on,
    its table plane fitted once); output ``grasp`` (`GraspResult`).

    Checks every `period_s` whether the selection is new (a different object, or a fresh look for
    the supervisor's next attempt); plans once for it and latches the result with the runners-up and
    predicted hands. Attempt k samples with the seed `config.seed + k` (a new look at the same scene
    gets new candidates, not the grasp that just failed).
    A failed selection is passed on as a failed `GraspResult` with its reason.
    """

    def __init__(self, config: PlannerConfig, period_s: float = 0.1, warm_up: bool = True):
        """`warm_up`: build the class templates and load the compiled kernels now, not in the first request."""
        super().__init__()
        if warm_up:
            warm_up_templates()
            compile_kernels()
        self._config = config
        self._selection = self.DeclareAbstractInputPort("selection", AbstractValue.Make(Selection(False, "")))
        self._segmentation = self.DeclareAbstractInputPort("segmentation", AbstractValue.Make(NO_SEGMENTATION))
        # (key, latest result, the first attempt's result)
        self._latched = self.DeclareAbstractState(AbstractValue.Make((None, WAITING, WAITING)))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)
        self.DeclareAbstractOutputPort("grasp", lambda: AbstractValue.Make(WAITING), self._calc,
                                       prerequisites_of_calc={self.abstract_state_ticket(self._latched)})

    @staticmethod
    def _key(selection: Selection):
        if not selection.ok:      # a definite failure (object not there...) is passed on once, with its reason
            return None if selection.reason == WAITING_SELECTION else ("failed", selection.reason, selection.attempt)
        return (selection.object_box, selection.part, selection.holder,
                int(selection.allowed_mask.sum()) if selection.allowed_mask is not None else 0, selection.attempt)

    def _update(self, context, state) -> None:
        selection = self._selection.Eval(context)
        key = self._key(selection)
        latched_key, _, first = context.get_abstract_state(self._latched).get_value()
        if key is None or key == latched_key:
            return
        if key[0] == "failed":
            result = GraspResult(False, f"no object to grasp: {selection.reason}", attempt=selection.attempt)
            state.get_mutable_abstract_state(self._latched).set_value(
                (key, result, result if selection.attempt == 0 else first))
            return
        config = dataclasses.replace(self._config, seed=self._config.seed + selection.attempt)
        result = dataclasses.replace(plan_grasp(selection, self._segmentation.Eval(context), config),
                                     attempt=selection.attempt)
        state.get_mutable_abstract_state(self._latched).set_value(
            (key, result, result if selection.attempt == 0 else first))

    def first_result(self, context) -> GraspResult:
        """The plan for the first attempt (what Table 7 times)."""
        return context.get_abstract_state(self._latched).get_value()[2]

    def _calc(self, context, output: AbstractValue) -> None:
        output.set_value(context.get_abstract_state(self._latched).get_value()[1])
