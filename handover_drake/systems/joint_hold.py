"""`JointHoldController`: holds the arm at a joint configuration (PD + gravity).

Stands in for the RMP controller until it exists: `ur5e.state` in,
`ur5e.actuation` out. The gravity model is a plant of the arm and gripper alone.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, LeafSystem

from handover_drake.control.joint_pd import JointPdGains, pd_gravity_torque


class JointHoldController(LeafSystem):
    """Joint PD plus gravity compensation toward a fixed configuration."""

    def __init__(self, arm_plant: MultibodyPlant, q_desired, gains: JointPdGains):
        super().__init__()
        self._plant = arm_plant
        self._plant_context = arm_plant.CreateDefaultContext()
        self._arm = arm_plant.GetModelInstanceByName("ur5e")
        self._q_desired = np.asarray(q_desired, dtype=float)
        self._gains = gains
        self.DeclareVectorInputPort("ur5e.state", 12)
        self.DeclareVectorOutputPort("ur5e.actuation", 6, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        x = self.get_input_port(0).Eval(context)
        q, v = x[:6], x[6:]
        self._plant.SetPositions(self._plant_context, self._arm, q)
        tau_g = self._plant.GetVelocitiesFromArray(
            self._arm, self._plant.CalcGravityGeneralizedForces(self._plant_context))
        output.SetFromVector(pd_gravity_torque(q, v, self._q_desired, tau_g, self._gains))
