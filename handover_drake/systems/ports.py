"""Optional input ports, evaluated cheaply.

`InputPort.HasValue` on an abstract port copies the value it finds (a deep copy of a
Python object), which at 500 Hz dominated the simulation. Whether a port is connected
does not change once a diagram is built, so it is asked once per system and remembered.
"""

from __future__ import annotations


class OptionalInputs:
    """Remembers, per input port, whether it has a value (connected or fixed)."""

    def __init__(self):
        self._connected: dict[int, bool] = {}

    def eval(self, port, context, default):
        index = int(port.get_index())
        connected = self._connected.get(index)
        if connected is None:
            connected = self._connected[index] = bool(port.HasValue(context))
        return port.Eval(context) if connected else default


def constant_source(value, name: str = "constant"):
    """A LeafSystem with one abstract output holding `value`, computed once.

    Drake's ConstantValueSource recomputes (and so deep-copies a Python value) whenever
    time advances; this one declares no prerequisites, so its cache is filled once.
    """
    from pydrake.common.value import AbstractValue
    from pydrake.systems.framework import LeafSystem

    class _Constant(LeafSystem):
        def __init__(self):
            super().__init__()
            self.set_name(name)
            self.DeclareAbstractOutputPort("value", lambda: AbstractValue.Make(value),
                                           lambda context, output: output.set_value(value),
                                           prerequisites_of_calc={self.nothing_ticket()})

    return _Constant()
