"""`PersonVisualizer`: the simulated person's spheres (hand, arm, body) drawn in Meshcat."""

from __future__ import annotations

from pydrake.common.value import AbstractValue
from pydrake.geometry import Meshcat, Rgba, Sphere
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

COLOURS = {"hand": Rgba(0.93, 0.75, 0.6, 1.0), "body": Rgba(0.3, 0.45, 0.7, 0.35)}


class PersonVisualizer(LeafSystem):
    """Publishes the ``person`` spheres at `period_s` (recorded too when Meshcat is recording)."""

    def __init__(self, meshcat: Meshcat, period_s: float = 1.0 / 30.0, prefix: str = "person"):
        super().__init__()
        self._meshcat, self._prefix = meshcat, prefix
        self._person = self.DeclareAbstractInputPort("person", AbstractValue.Make(()))
        self._drawn: set[str] = set()
        self.DeclarePeriodicPublishEvent(period_s, 0.0, self._publish)

    def _publish(self, context) -> EventStatus:
        for sphere in self._person.Eval(context):
            path = f"{self._prefix}/{sphere.name.replace(' ', '_')}"
            if path not in self._drawn:
                self._meshcat.SetObject(path, Sphere(sphere.radius_m),
                                        COLOURS.get(sphere.name, Rgba(0.93, 0.75, 0.6, 0.8)))
                self._drawn.add(path)
            self._meshcat.SetTransform(path, RigidTransform(sphere.centre_W), context.get_time())
        return EventStatus.Succeeded()
