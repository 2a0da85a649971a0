"""Gripper shells: width command to finger set-point, finger state to width.

The finger joints are coupled (q_left = q_right) and only the left one is
actuated, by the plant's implicit PD whose effort limit is the grip force limit;
so the width command becomes a set-point of the left joint, and the width is
q_left + q_right.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

MAX_WIDTH_M = 0.085


def finger_setpoint(width_m: float) -> np.ndarray:
    """Desired (q, v) of the actuated finger joint for an opening width (clipped to the stroke)."""
    width = float(np.clip(np.nan_to_num(width_m, nan=MAX_WIDTH_M), 0.0, MAX_WIDTH_M))
    return np.array([width / 2.0, 0.0])


def finger_width(finger_state: np.ndarray) -> np.ndarray:
    """(width, width rate) from the gripper's state [q_left, q_right, v_left, v_right]."""
    return np.array([finger_state[0] + finger_state[1], finger_state[2] + finger_state[3]])


class GripperCommandToSetpoint(LeafSystem):
    """`gripper.command` (opening width, m) in; the finger PD's desired state out."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("width", 1)
        self.DeclareVectorOutputPort("desired_state", 2, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(finger_setpoint(self.get_input_port(0).Eval(context)[0]))


class GripperWidthSensor(LeafSystem):
    """The gripper's joint state in; `gripper.state` = (width m, width rate m/s) out."""

    def __init__(self):
        super().__init__()
        self.DeclareVectorInputPort("finger_state", 4)
        self.DeclareVectorOutputPort("state", 2, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        output.SetFromVector(finger_width(self.get_input_port(0).Eval(context)))
