"""`HandoverSupervisor`: the handover phases as a Drake system, a shell over `supervision.py`.

Inputs ``grasp`` (`GraspResult`), ``ur5e.state``, ``gripper.state`` (width, rate) and,
optionally, ``person`` (spheres of the person, from the person tracker or `SimulatedHand`) and ``stop``
(a `supervision.STOP_REASONS` code: above 0 stops the handover with the arm held where it is) and
``wait`` (above 0.5: stay observing, the person has not confirmed the plan; `ConfirmGate`). Outputs ``X_WG_desired``,
``gripper.command``, ``q_desired`` (the IK solution of the set-point, the route hint),
``phase`` (index into `supervision.PHASES`), ``attempt`` (the try at the request: the
selector looks again when it grows) and ``obstacles`` for the RMP controller
(`HandoverSequence.obstacles`: the scene spheres of the grasp plan and the person's).
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import LeafSystem

from handover_drake.arm_model import ArmModel
from handover_drake.messages import GraspResult
from handover_drake.supervision import PHASES, HandoverSequence
from handover_drake.systems.ports import OptionalInputs

PENDING = GraspResult(False, "waiting for a grasp", pending=True)
NO_STOP = np.zeros(1)


class HandoverSupervisor(LeafSystem):
    """The Drake shell over `supervision.HandoverSequence`: it latches the sequence's state and decides
    every `period_s`."""

    def __init__(self, core: HandoverSequence, arm: ArmModel, period_s: float = 0.01):
        super().__init__()
        self._core, self._arm = core, arm
        self._optional = OptionalInputs()
        self._obstacles: tuple = (None, None, None, ())
        n = len(arm.effort_limits)
        self._grasp = self.DeclareAbstractInputPort("grasp", AbstractValue.Make(PENDING))
        self._arm_state = self.DeclareVectorInputPort("ur5e.state", 2 * n)
        self._gripper = self.DeclareVectorInputPort("gripper.state", 2)
        self._person = self.DeclareAbstractInputPort("person", AbstractValue.Make(()))
        self._stop = self.DeclareVectorInputPort("stop", 1)
        self._wait = self.DeclareVectorInputPort("wait", 1)
        self._state = self.DeclareAbstractState(AbstractValue.Make(core.initial_state()))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_s, 0.0, self._update)
        tickets = {self.all_state_ticket()}
        self.DeclareAbstractOutputPort("X_WG_desired", lambda: AbstractValue.Make(RigidTransform()),
                                       lambda c, o: o.set_value(RigidTransform(self.state(c).X_WD)),
                                       prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("gripper.command", 1,
                                     lambda c, o: o.SetFromVector([core.gripper_command(self.state(c))]),
                                     prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("q_desired", n, self._calc_q_desired, prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("phase", 1, lambda c, o: o.SetFromVector([PHASES.index(self.state(c).phase)]),
                                     prerequisites_of_calc=tickets)
        self.DeclareVectorOutputPort("attempt", 1, lambda c, o: o.SetFromVector([self.state(c).attempt]),
                                     prerequisites_of_calc=tickets)
        self.DeclareAbstractOutputPort("obstacles", lambda: AbstractValue.Make(()), self._calc_obstacles,
                                       prerequisites_of_calc={self.all_state_ticket(),
                                                              self._grasp.ticket(), self._person.ticket()})

    @property
    def core(self) -> HandoverSequence:
        """The pure decision code this system wraps."""
        return self._core

    def state(self, context):
        return context.get_abstract_state(self._state).get_value()

    def _grasp_result(self, context) -> GraspResult | None:
        result = self._optional.eval(self._grasp, context, PENDING)
        return None if result.pending else result

    def _update(self, context, state) -> None:
        n = len(self._arm.effort_limits)
        x = self._arm_state.Eval(context)
        X_WG, V_WG = self._arm.grasp_frame_motion(x[:n], x[n:])
        stop = self._optional.eval(self._stop, context, NO_STOP)[0]
        if stop > 0.0:
            new = self._core.stop(self.state(context), context.get_time(), x[:n], X_WG, round(stop))
            state.get_mutable_abstract_state(0).set_value(new)
            return
        if self.state(context).phase == "observe" and self._optional.eval(self._wait, context, NO_STOP)[0] > 0.5:
            return                                   # holding the observation pose until the person confirms
        result = self._grasp_result(context)
        person_point = None if result is None else result.person_point_W
        new = self._core.step(self.state(context), context.get_time(), x[:n], X_WG, float(np.linalg.norm(V_WG[3:])),
                              float(self._gripper.Eval(context)[0]), result, person_point)
        state.get_mutable_abstract_state(0).set_value(new)

    def _calc_q_desired(self, context, output) -> None:
        q_D = self.state(context).q_D
        output.SetFromVector(q_D if q_D is not None else self._core.q_observe)

    def _calc_obstacles(self, context, output) -> None:
        result = self._grasp_result(context)
        scene = () if result is None else result.obstacles
        person = self._optional.eval(self._person, context, ())
        state = self.state(context)
        last = self._obstacles                  # the same tuple while its inputs are (the controller keeps the
        if not (last[0] is scene and last[1] is person and last[2] == state.phase):   # arrays it made of it)
            self._obstacles = (scene, person, state.phase, self._core.obstacles(state, scene, person))
        output.set_value(self._obstacles[3])
