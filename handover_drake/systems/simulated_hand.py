"""`SimulatedHand`: the person's hand at the handover, a shell over `person.hand.HandModel`.

Reads the true pose and velocity of the object the person asked for (``object_states``: the free
body's state of each object it may take, 13 numbers each, the station's ``<object>.state``; the person
is not perception) and ``gripper.state`` (to feel whether the robot still grips). Outputs ``hand_pose``, ``applied_spatial_force``
(its hold on the object, for the plant) and ``person`` (spheres the robot keeps clear
of). Updated at `period_s` in discrete time.

`SimulatedHand.taking_any` is the hand of a person whose wish the simulation does not know (a real
person at the monitor, `live`): it takes whichever object the robot presents, the moved object nearest
the gripper while it waits, by that object's standard part (it reads ``body_poses`` for that, at 50 Hz).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem

from handover_drake.person.hand import (
    HAND_POSITION,
    MODES,
    HandModel,
    presented_candidate,
    state_from_vector,
    state_to_vector,
)

HOLDING = MODES.index("hold")   # the mode's number in the hand's state vector
WATCH_EVERY = 10          # a hand taking any object looks for the presented one every 10 updates (50 Hz)
FREE_BODY_STATE = 13      # a free body's state: quaternion (w, x, y, z), position, angular and linear velocity in W


def pose_from_state(x: np.ndarray) -> np.ndarray:
    """X_WB (4 x 4) from a free body's state: Drake's rotation of a quaternion that need not be of unit norm
    (the simulator's drifts by 1e-5 in a grasp; pydrake's `Quaternion` refuses it), scaled by 2 / |q|^2 as
    `RotationMatrix(Quaternion)` does; within 1e-15 of the plant's pose."""
    w, qx, qy, qz = x[:4]
    s = 2.0 / (w * w + qx * qx + qy * qy + qz * qz)
    sx, sy, sz = s * qx, s * qy, s * qz
    X = np.eye(4)
    X[:3, :3] = [[1.0 - sy * qy - sz * qz, sy * qx - sz * w, sz * qx + sy * w],
                 [sy * qx + sz * w, 1.0 - sx * qx - sz * qz, sz * qy - sx * w],
                 [sz * qx - sy * w, sz * qy + sx * w, 1.0 - sx * qx - sy * qy]]
    X[:3, 3] = x[4:7]
    return X


class SimulatedHand(LeafSystem):
    def __init__(self, model: HandModel, body_index, period_s: float = 0.002, open_margin_m: float = 0.005,
                 others=(), gripper_body_index=None):
        """`others`, `gripper_body_index`: `taking_any`'s."""
        super().__init__()
        self._candidates = ((model, body_index), *others)
        self._gripper_body = gripper_body_index
        self._period, self._open_margin = period_s, open_margin_m
        self._person_spheres: tuple = (None, ())
        self._no_force: tuple = (None, [])
        self._poses = None
        # The object's state as a vector (its pose in `body_poses` costs a list of every body's, 36 us, twice a step).
        self._objects = self.DeclareVectorInputPort("object_states", FREE_BODY_STATE * len(self._candidates))
        if len(self._candidates) > 1:
            self._poses = self.DeclareAbstractInputPort("body_poses", AbstractValue.Make([RigidTransform()]))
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
        return cls(*candidates[0], period_s=period_s, open_margin_m=open_margin_m, others=candidates[1:],
                   gripper_body_index=gripper_body_index)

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

    @property
    def body_indices(self) -> tuple:
        """The bodies of the objects it may take, in the order of ``object_states``."""
        return tuple(body for _, body in self._candidates)

    def _object(self, context, k: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(X_WO, V_WO [w, v]) of candidate k (default: the chosen one)."""
        k = self._chosen_index(context) if k is None else k
        x = self._objects.Eval(context)[FREE_BODY_STATE * k:FREE_BODY_STATE * (k + 1)]
        return pose_from_state(x), x[7:]

    def _watch(self, context) -> int:
        """The candidate a waiting hand watches (`person.hand.presented_candidate`)."""
        poses = self._poses.Eval(context)
        return presented_candidate([model for model, _ in self._candidates],
                                   [poses[int(body)].GetAsMatrix4() for _, body in self._candidates],
                                   poses[int(self._gripper_body)].translation())

    def _update(self, context, discrete_state) -> None:
        old = stored = self.hand_state(context)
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
        if new is stored:                          # waiting, nothing changed: the state stays as it is
            return
        if old.mode != "hold" and new.mode == "hold":
            discrete_state.get_mutable_vector(self._grip_width).SetFromVector([self._gripper.Eval(context)[0]])
        discrete_state.get_mutable_vector(self._state).SetFromVector(state_to_vector(new))

    def _calc_pose(self, context, output) -> None:
        output.set_value(RigidTransform(self.model_in(context).X_WH(self.hand_state(context))))

    def _calc_force(self, context, output) -> None:
        if context.get_discrete_state(self._state).get_value()[0] != HOLDING:     # no hold, no force
            body = self.body_index_in(context)                                   # (`HandModel.force`)
            if self._no_force[0] != body:
                self._no_force = (body, [self._applied(body, np.zeros(3), np.zeros(3), np.zeros(3))])
            output.set_value(self._no_force[1])
            return
        s = self.hand_state(context)
        model = self.model_in(context)
        X_WO, V_WO = self._object(context)
        grip_width = context.get_discrete_state(self._grip_width).get_value()[0]
        gripping = self._gripper.Eval(context)[0] < grip_width + self._open_margin
        torque, force = model.force(s, X_WO, V_WO, gripping)
        output.set_value([self._applied(self.body_index_in(context), model.com_O, torque, force)])

    @staticmethod
    def _applied(body, p_BoBq_B, torque, force) -> ExternallyAppliedSpatialForce:
        applied = ExternallyAppliedSpatialForce()
        applied.body_index, applied.p_BoBq_B, applied.F_Bq_W = body, p_BoBq_B, SpatialForce(torque, force)
        return applied

    def _calc_person(self, context, output) -> None:
        """The person's spheres; the same tuple while the hand stays put (the controller keeps the arrays it
        made of the last one: this output changes with the hand's state at every step)."""
        model, x = self.model_in(context), context.get_discrete_state(self._state).get_value()
        key = (id(model), x[HAND_POSITION].tobytes())
        if self._person_spheres[0] != key:
            self._person_spheres = (key, model.obstacles(state_from_vector(x)))
        output.set_value(self._person_spheres[1])
