"""`FrameSampler`: pulls camera images at a fixed rate, as a real camera would deliver them.

RgbdSensor renders lazily, when someone evaluates its ports; this system
evaluates the connected ones on a periodic publish event (10 Hz by default), keeps the latest
frame and records how long each frame took to render (for `bench station`).
"""

from __future__ import annotations

import time

from pydrake.common.value import AbstractValue
from pydrake.systems.framework import EventStatus, LeafSystem
from pydrake.systems.sensors import ImageDepth32F, ImageLabel16I, ImageRgba8U


class FrameSampler(LeafSystem):
    """Evaluates `rgb_image`, `depth_image` and `label_image` every `period_s`."""

    def __init__(self, period_s: float = 0.1):
        super().__init__()
        self._ports = [
            self.DeclareAbstractInputPort("rgb_image", AbstractValue.Make(ImageRgba8U())),
            self.DeclareAbstractInputPort("depth_image", AbstractValue.Make(ImageDepth32F())),
            self.DeclareAbstractInputPort("label_image", AbstractValue.Make(ImageLabel16I())),
        ]
        self.render_times_s: list[float] = []
        self.latest: dict[str, object] = {}
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._sample)

    def _sample(self, context) -> EventStatus:
        start = time.perf_counter()
        for port in self._ports:
            if port.HasValue(context):
                self.latest[port.get_name()] = port.Eval(context)
        self.render_times_s.append(time.perf_counter() - start)
        return EventStatus.Succeeded()
