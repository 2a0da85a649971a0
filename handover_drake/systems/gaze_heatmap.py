"""`GazeHeatmap`: gaze rays in, smoothed pixel of interest and heatmap out (paper Eq. 2-4)."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem

from handover_drake.perception.gaze import GazeSmoother


class GazeHeatmap(LeafSystem):
    """Samples `gaze_direction` and `head_position` at the face camera's rate.

    Outputs ``pixel_of_interest`` (NaN until the first good ray), ``heatmap``
    (H x W, sums to 1; flat until the first good ray) and ``gaze_valid`` (1 when
    the latest sample hit the screen, 0 for a ray that was NaN, parallel to the
    monitor, behind the head or off the screen: such a sample leaves the estimate
    as it was).
    """

    def __init__(self, smoother: GazeSmoother, period_s: float = 1.0 / 30.0):
        super().__init__()
        self._smoother = smoother
        self._direction = self.DeclareVectorInputPort("gaze_direction", 3)
        self._head = self.DeclareVectorInputPort("head_position", 3)
        self._state = self.DeclareDiscreteState(smoother.initial_state())
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._step)
        self.DeclareVectorOutputPort("pixel_of_interest", 2, self._calc_pixel,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareAbstractOutputPort("heatmap", lambda: AbstractValue.Make(smoother.empty_heatmap()),
                                       self._calc_heatmap, prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("gaze_valid", 1, self._calc_valid, prerequisites_of_calc={self.xd_ticket()})

    def _step(self, context, discrete_state) -> None:
        state = context.get_discrete_state(self._state).get_value()
        new, _ = self._smoother.step(state, self._head.Eval(context), self._direction.Eval(context))
        discrete_state.get_mutable_vector(self._state).SetFromVector(new)

    def _value(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _calc_pixel(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._smoother.pixel(self._value(context)))

    def _calc_heatmap(self, context, output: AbstractValue) -> None:
        output.set_value(self._smoother.heatmap(self._value(context)))

    def _calc_valid(self, context, output: BasicVector) -> None:
        output.SetFromVector([self._value(context)[3]])
