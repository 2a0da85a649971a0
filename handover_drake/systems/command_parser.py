"""`CommandParser`: the person's utterance in, a `ParsedCommand` out (paper, Language Parsing)."""

from __future__ import annotations

from typing import Callable

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from handover_drake.messages import ParsedCommand
from handover_drake.perception.language import parse_cached


class CommandParser(LeafSystem):
    """Parses `utterance` (str) into `command`; each distinct text is parsed once.

    An empty utterance (the person has not spoken yet) gives a command with no
    object and the reason "no utterance yet".
    """

    def __init__(self, parser: Callable[[str], ParsedCommand] = parse_cached):
        super().__init__()
        self._parser = parser
        self._last: tuple[str, ParsedCommand] | None = None
        self.DeclareAbstractInputPort("utterance", AbstractValue.Make(""))
        self.DeclareAbstractOutputPort("command", lambda: AbstractValue.Make(ParsedCommand("", None)),
                                       self._calc)

    def _calc(self, context, output: AbstractValue) -> None:
        text = self.get_input_port(0).Eval(context)
        if not text or not text.strip():
            output.set_value(ParsedCommand(text or "", None, reason="no utterance yet"))
            return
        if self._last is None or self._last[0] != text:
            self._last = (text, self._parser(text))
        output.set_value(self._last[1])
