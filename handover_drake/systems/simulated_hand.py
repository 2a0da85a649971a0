"""`SimulatedHand`: the person's hand at the handover, a shell over `person.hand.HandModel`.

Reads the true pose and velocity of the object the person asked for (``body_poses``,
``body_spatial_velocities``: the person is not perception) and ``gripper.state`` (to
feel whether the robot still grips). Outputs ``hand_pose``, ``applied_spatial_force``
(its hold on the object, for the plant) and ``person`` (spheres the robot keeps clear
of). Updated at `period_s` in discrete time.

`SimulatedHand.taking_any` is the hand of a person whose wish the simulation does not know (a real
person at the monitor, `live`): it takes whichever object the robot presents, the moved object nearest
the gripper while it waits, by that object's standard part.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce, SpatialVelocity
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from handover_drake.person.hand import (
    HandModel,
    presented_candidate,
    state_from_vector,
    state_to_vector,
)

WATCH_EVERY = 10          # a hand taking any object looks for the presented one every 10 updates (50 Hz)


class SimulatedHand(LeafSystem):
    def __init__(self, model: HandModel, body_index, period_s: float = 0.002, open_margin_m: float = 0.005):
        super().__init__()
        self._candidates = ((model, body_index),)
        self._gripper_body = None
        self._period, self._open_margin = period_s, open_margin_m
        self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
        self._velocities = self.DeclareAbstractInputPort("body_spatial_velocities",
                                                         AbstractValue.Make([SpatialVelocity()]))
        self._gripper = self.DeclareVectorInputPort("gripper.state", 2)
        # The hand's state as numbers (a vector state is not deep-copied at every update, unlike a Python
        # object), and the finger width when it took hold.
        self._state = self.DeclareDiscreteState(state_to_vector(model.initial_state()))
        self._grip_width = self.DeclareDiscreteState(1)
        self._chosen = self.DeclareDiscreteState(np.zeros(1))          # which candidate the hand is after
        self.DeclarePeriodicDiscreteUpdateEvent(period_s, 0.0, self._update)
        self.DeclareAbstractOutputPort("hand_pose", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose,
                                       prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareAbstractOutputPort("applied_spatial_force",
                                       lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
                                       self._calc_force, prerequisites_of_calc={self.all_state_ticket()})
        self.DeclareAbstractOutputPort("person", lambda: AbstractValue.Make(()), self._calc_person,
                                       prerequisites_of_calc={self.all_state_ticket()})

    @classmethod
    def taking_any(cls, candidates, gripper_body_index, period_s: float = 0.002,
                   open_margin_m: float = 0.005) -> SimulatedHand:
        """A hand that takes whichever of `candidates` ((HandModel, body index) pairs, one per object) the
        robot presents: while it waits it watches the object that has moved from its rest nearest the body
        `gripper_body_index` (none moved: the first), and keeps to it from the moment it reaches."""
        candidates = tuple(candidates)
        if not candidates:
            raise ValueError("the hand needs at least one object it may take")
        hand = cls(*candidates[0], period_s=period_s, open_margin_m=open_margin_m)
        hand._candidates, hand._gripper_body = candidates, gripper_body_index
        return hand

    @property
    def model(self) -> HandModel:
        """The hand model of the object it is after (the only one, unless `taking_any`; see `model_in`)."""
        return self._candidates[0][0]

    def model_in(self, context) -> HandModel:
        return self._candidates[self._chosen_index(context)][0]

    def body_index_in(self, context):
        """The body of the object the hand is after (holds, once it reaches)."""
        return self._candidates[self._chosen_index(context)][1]

    def _chosen_index(self, context) -> int:
        return int(context.get_discrete_state(self._chosen).get_value()[0])

    def hand_state(self, context):
        return state_from_vector(context.get_discrete_state(self._state).get_value())

    def _object(self, context, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        body = int(self._candidates[self._chosen_index(context) if k is None else k][1])
        X = self._poses.Eval(context)[body].GetAsMatrix4()
        V = self._velocities.Eval(context)[body]
        return X, np.concatenate([V.rotational(), V.translational()])

    def _watch(self, context) -> int:
        """The candidate a waiting hand watches (`person.hand.presented_candidate`)."""
        poses = self._poses.Eval(context)
        return presented_candidate([model for model, _ in self._candidates],
                                   [poses[int(body)].GetAsMatrix4() for _, body in self._candidates],
                                   poses[int(self._gripper_body)].translation())

    def _update(self, context, discrete_state) -> None:
        old = self.hand_state(context)
        k = self._chosen_index(context)
        step = round(context.get_time() / self._period)
        if len(self._candidates) > 1 and old.mode == "wait" and step % WATCH_EVERY == 0:
            watched = self._watch(context)
            if watched != k:                       # another object: its own settling time from now
                k, old = watched, dataclasses.replace(old, settled_since_s=None)
                discrete_state.get_mutable_vector(self._chosen).SetFromVector([float(k)])
        model = self._candidates[k][0]
        X_WO, V_WO = self._object(context, k)
        new = model.step(old, context.get_time(), self._period, X_WO, V_WO[3:])
        if old.mode != "hold" and new.mode == "hold":
            discrete_state.get_mutable_vector(self._grip_width).SetFromVector([self._gripper.Eval(context)[0]])
        discrete_state.get_mutable_vector(self._state).SetFromVector(state_to_vector(new))

    def _calc_pose(self, context, output) -> None:
        output.set_value(RigidTransform(self.model_in(context).X_WH(self.hand_state(context))))

    def _calc_force(self, context, output) -> None:
        s = self.hand_state(context)
        model = self.model_in(context)
        X_WO, V_WO = self._object(context)
        grip_width = context.get_discrete_state(self._grip_width).get_value()[0]
        gripping = self._gripper.Eval(context)[0] < grip_width + self._open_margin
        torque, force = model.force(s, X_WO, V_WO, gripping)
        applied = ExternallyAppliedSpatialForce()
        applied.body_index = self.body_index_in(context)
        applied.p_BoBq_B = model.com_O
        applied.F_Bq_W = SpatialForce(torque, force)
        output.set_value([applied])

    def _calc_person(self, context, output) -> None:
        output.set_value(self.model_in(context).obstacles(self.hand_state(context)))
