"""The values that travel on the Diagram's abstract ports (small frozen dataclasses)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Holder = Literal["human", "robot"]


@dataclass(frozen=True)
class ParsedCommand:
    """What the person asked for; None where the command does not say, with the reason."""

    text: str
    object: str | None
    part: str | None = None
    holder: Holder | None = None
    reason: str = ""          # why a field is None, for the person and the log

    def as_dict(self) -> dict:
        return {"object": self.object, "part": self.part, "holder": self.holder}
