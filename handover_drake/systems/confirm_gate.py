"""`ConfirmGate`: the robot waits for the person's confirmation of its choice before it moves (`live --confirm`).

``wait`` (to the supervisor's optional input of that name) is 1 until `confirm()` is called after the
latest utterance (``said_at`` from the `CommandSource`): a new utterance asks for a new confirmation.
`again()` (the page's "ask again") withdraws the command (`CommandSource.clear`) and waits for a new
one. Both are thread-safe (the monitor page's buttons call them from its server's threads).
"""

from __future__ import annotations

import threading

import numpy as np
from pydrake.systems.framework import LeafSystem


class ConfirmGate(LeafSystem):
    def __init__(self, command_source=None, period_s: float = 0.05):
        super().__init__()
        self._command = command_source
        self._lock = threading.Lock()
        self._confirmed_pending = False
        self._said_at = self.DeclareVectorInputPort("said_at", 1)
        # [confirmed (0/1), the utterance time it confirms (NaN: none)]
        self._state = self.DeclareDiscreteState(np.array([0.0, np.nan]))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._step)
        self.DeclareVectorOutputPort("wait", 1, lambda c, o: o.SetFromVector([1.0 - self._value(c)[0]]),
                                     prerequisites_of_calc={self.xd_ticket()})

    def confirm(self) -> None:
        """The person agrees with what the page shows: the robot may go (any thread)."""
        with self._lock:
            self._confirmed_pending = True

    def again(self) -> None:
        """Ask again: the command is withdrawn and the robot waits for a new one (any thread)."""
        with self._lock:
            self._confirmed_pending = False
        if self._command is not None:
            self._command.clear()

    def _value(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state).get_value()

    def _step(self, context, discrete_state) -> None:
        confirmed, confirmed_at = self._value(context)
        said_at = self._said_at.Eval(context)[0]
        with self._lock:
            pressed, self._confirmed_pending = self._confirmed_pending, False
        if pressed and np.isfinite(said_at):
            confirmed, confirmed_at = 1.0, said_at
        elif confirmed and not (np.isfinite(said_at) and said_at == confirmed_at):
            confirmed, confirmed_at = 0.0, np.nan          # a new utterance, or withdrawn: ask anew
        discrete_state.get_mutable_vector(0).SetFromVector([confirmed, confirmed_at])
