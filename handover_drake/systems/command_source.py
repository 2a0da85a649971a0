"""`CommandSource`: what the person says, on the parser's ``utterance`` port when it arrives.

The words come from anywhere outside the simulation, thread-safe: `say(text)` (the monitor page's text
box, a speech recogniser's thread), or a fixed text said at `at_s` (``live --command``); `clear()`
withdraws them (the page's "ask again"). Checked every
`period_s`; the latest utterance stays on the port until another arrives (the parser and selector
latch on a new text, as with the simulated person). ``said_at`` is the simulated time it arrived (NaN
before).
"""

from __future__ import annotations

import queue

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem


CLEAR = object()          # in the inbox: withdraw the utterance


class CommandSource(LeafSystem):
    def __init__(self, text: str | None = None, at_s: float = 0.0, period_s: float = 0.05):
        super().__init__()
        self._inbox: queue.SimpleQueue[str] = queue.SimpleQueue()
        self._scheduled = (text, at_s) if text else None
        self._text = self.DeclareAbstractState(AbstractValue.Make(""))
        self._said_at = self.DeclareDiscreteState(np.array([np.nan]))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._step)
        self.DeclareAbstractOutputPort("utterance", lambda: AbstractValue.Make(""),
                                       lambda c, o: o.set_value(c.get_abstract_state(self._text).get_value()),
                                       prerequisites_of_calc={self.abstract_state_ticket(self._text)})
        self.DeclareVectorOutputPort("said_at", 1,
                                     lambda c, o: o.SetFromVector(c.get_discrete_state(self._said_at).get_value()),
                                     prerequisites_of_calc={self.xd_ticket()})

    def say(self, text: str) -> None:
        """Queue an utterance (any thread); it reaches the port at the next check."""
        if not isinstance(text, str):
            raise TypeError(f"an utterance is text, got {type(text).__name__}")
        if text.strip():
            self._inbox.put(text.strip())

    def clear(self) -> None:
        """Withdraw what was said (any thread): the port goes empty until a new utterance."""
        self._inbox.put(CLEAR)

    def _step(self, context, state) -> None:
        text = None
        if self._scheduled is not None and context.get_time() >= self._scheduled[1] \
                and not context.get_abstract_state(int(self._text)).get_value():
            text = self._scheduled[0]
        while True:
            try:
                text = self._inbox.get_nowait()
            except queue.Empty:
                break
        if text is CLEAR:
            self._scheduled = None
            state.get_mutable_abstract_state(int(self._text)).set_value("")
            state.get_mutable_discrete_state(int(self._said_at)).SetFromVector([np.nan])
        elif text is not None and text != context.get_abstract_state(int(self._text)).get_value():
            state.get_mutable_abstract_state(int(self._text)).set_value(text)
            state.get_mutable_discrete_state(int(self._said_at)).SetFromVector([context.get_time()])
