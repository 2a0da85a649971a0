"""`SimulatedUser`: the person at the monitor, standing in for a participant.

Not perception: it may know ground truth (which object it wants and where that
object is in the image), given to it as a `GazeSimulator`. It outputs what the
gaze estimator would report about this person (``gaze_direction`` and the
calibrated ``head_position``) and the spoken ``utterance`` once the person has
said it (the hand they hold out is `SimulatedHand`'s). When
``displayed_gaze`` is connected (the GazeHeatmap's pixel of interest, the dot on
the monitor), the person steers that dot onto what they look at.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from handover_drake.person.participants import GazeSimulator


class SimulatedUser(LeafSystem):
    """Gaze stream at the face camera's rate, an utterance after `speak_done_s`."""

    def __init__(self, gaze: GazeSimulator, utterance: str = "", speak_done_s: float = 3.0):
        super().__init__()
        self._gaze = gaze
        self._utterance = utterance
        self._speak_done_s = speak_done_s
        self._displayed = self.DeclareVectorInputPort("displayed_gaze", 2)
        # State: [frame index, aim offset u, aim offset v].
        self._state = self.DeclareDiscreteState(np.concatenate([[0.0], gaze.initial_aim()]))
        self.DeclarePeriodicDiscreteUpdateEvent(1.0 / gaze.rate_hz, 0.0, self._step)
        tickets = {self.xd_ticket()}
        self.DeclareVectorOutputPort("gaze_direction", 3, lambda c, o: o.SetFromVector(self._sample(c)[0]),
                                     prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("head_position", 3, lambda c, o: o.SetFromVector(self._sample(c)[1]),
                                     prerequisites_of_calc=tickets)
        self.DeclareAbstractOutputPort("utterance", lambda: AbstractValue.Make(""), self._calc_utterance,
                                       prerequisites_of_calc={self.time_ticket()})

    def _sample(self, context):
        k, aim_u, aim_v = context.get_discrete_state(self._state).get_value()
        return self._gaze.frame(int(k), np.array([aim_u, aim_v]))

    def _step(self, context, discrete_state) -> None:
        k, aim_u, aim_v = context.get_discrete_state(self._state).get_value()
        aim = np.array([aim_u, aim_v])
        if self._displayed.HasValue(context):
            aim = self._gaze.correct_aim(aim, int(k), self._displayed.Eval(context))
        discrete_state.get_mutable_vector(self._state).SetFromVector(np.concatenate([[k + 1.0], aim]))

    def _calc_utterance(self, context, output: AbstractValue) -> None:
        output.set_value(self._utterance if context.get_time() >= self._speak_done_s else "")
