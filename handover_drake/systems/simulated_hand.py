"""`SimulatedHand`: the person's hand at the handover, a shell over `person.hand.HandModel`.

Reads the true pose and velocity of the object the person asked for (``body_poses``,
``body_spatial_velocities``: the person is not perception) and ``gripper.state`` (to
feel whether the robot still grips). Outputs ``hand_pose``, ``applied_spatial_force``
(its hold on the object, for the plant) and ``person`` (spheres the robot keeps clear
of). Updated at `period_s` in discrete time.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from handover_drake.person.hand import HandModel, state_from_vector, state_to_vector


class SimulatedHand(LeafSystem):
    def __init__(self, model: HandModel, body_index, period_s: float = 0.002, open_margin_m: float = 0.005):
        super().__init__()
        self._model, self._body, self._period = model, body_index, period_s
        self._open_margin = open_margin_m
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort("body_spatial_velocities",
                                                         AbstractValue.Make([SpatialVelocity()]))
        self._gripper = self.DeclareVectorInputPort("gripper.state", 2)
        # The hand's state as numbers (a vector state is not deep-copied at every update, unlike a Python
        # object), and the finger width when it took hold.
        self._state = self.DeclareDiscreteState(state_to_vector(model.initial_state()))
        self._grip_width = self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.DeclareAbstractOutputPort("hand_pose", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose,
                                       prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareAbstractOutputPort("applied_spatial_force",
                                       lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                                       self._calc_force, prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareAbstractOutputPort("person", lambda: AbstractValue.Make(()), self._calc_person,
                                       prerequisites_of_calc={self.all_state_ticket()})

    @property
    def model(self) -> HandModel:
        return self._model

    def hand_state(self, context):
        return state_from_vector(context.get_discrete_state(self._state).get_value())

    def _object(self, context) -> tuple[np.ndarray, np.ndarray]:
        X = self._poses.Eval(context)[int(self._body)].GetAsMatrix4()
        V = self._velocities.Eval(context)[int(self._body)]
        return X, np.concatenate([V.rotational(), V.translational()])

    def _update(self, context, discrete_state) -> None:
        X_WO, V_WO = self._object(context)
        old = self.hand_state(context)
        new = self._model.step(old, context.get_time(), self._period, X_WO, V_WO[3:])
        if old.mode != "hold" and new.mode == "hold":
            discrete_state.get_mutable_vector(self._grip_width).SetFromVector([self._gripper.Eval(context)[0]])
        discrete_state.get_mutable_vector(self._state).SetFromVector(state_to_vector(new))

    def _calc_pose(self, context, output) -> None:
        output.set_value(RigidTransform(self._model.X_WH(self.hand_state(context))))

    def _calc_force(self, context, output) -> None:
        s = self.hand_state(context)
        X_WO, V_WO = self._object(context)
        grip_width = context.get_discrete_state(self._grip_width).get_value()[0]
        gripping = self._gripper.Eval(context)[0] < grip_width + self._open_margin
        torque, force = self._model.force(s, X_WO, V_WO, gripping)
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self._body
        applied.p_BoBq_B = self._model.com_O
        applied.F_Bq_W = SpatialForce(torque, force)
        output.set_value([applied])

    def _calc_person(self, context, output) -> None:
        output.set_value(self._model.obstacles(self.hand_state(context)))
