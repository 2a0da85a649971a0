"""`StopSwitch`: the live person's ways to stop the handover, on the supervisor's ``stop`` input.

``stop`` carries a `supervision.STOP_REASONS` code, 0 while nothing asks to stop: `request(code)` from any
thread (the monitor page's cancel, Ctrl+C), or ``camera_lost`` (the face camera's output) going to 1.
The first code latches: a stopped handover stays stopped.
"""

from __future__ import annotations

import threading

import numpy as np
from pydrake.systems.framework import LeafSystem

from handover_drake.supervision import STOP_REASONS
from handover_drake.systems.ports import OptionalInputs

CANCELLED, CAMERA_LOST, INTERRUPTED = 1, 2, 3


class StopSwitch(LeafSystem):
    def __init__(self, period_s: float = 0.01):
        super().__init__()
        self._requested = 0
        self._lock = threading.Lock()
        self._optional = OptionalInputs()
        self._camera_lost = self.DeclareVectorInputPort("camera_lost", 1)
        self._code = self.DeclareDiscreteState(np.zeros(1))
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._step)
        self.DeclareVectorOutputPort("stop", 1, lambda c, o: o.SetFromVector(c.get_discrete_state(0).get_value()),
                                     prerequisites_of_calc={self.xd_ticket()})

    def request(self, code: int = CANCELLED) -> None:
        """Ask to stop (any thread): `CANCELLED`, `INTERRUPTED` (`supervision.STOP_REASONS`)."""
        if int(code) not in STOP_REASONS:
            raise ValueError(f"unknown stop code {code}; known: {STOP_REASONS}")
        with self._lock:
            self._requested = self._requested or int(code)

    def _step(self, context, discrete_state) -> None:
        if context.get_discrete_state(0).get_value()[0] > 0.0:
            return
        with self._lock:
            code = self._requested
        if not code and self._optional.eval(self._camera_lost, context, np.zeros(1))[0] > 0.5:
            code = CAMERA_LOST
        if code:
            discrete_state.get_mutable_vector(0).SetFromVector([float(code)])
