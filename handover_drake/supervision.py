"""The handover sequence (paper, Algorithm 3, lines 8-9) as a pure state machine.

Phases: observe -> approach (pre-grasp `pregrasp_m` back along the approach axis, then
the grasp) -> grasp (close until the force limit) -> lift -> transport (to the handover
pose G_U) -> present (wait for the person's pull) -> release -> retreat -> done; or
failed, with the reason, from wherever it went wrong, always ending with the arm held
still or backed away and nothing dropped on purpose.

* G_U sits at `handover_xyz` and is the grasp orientation turned about the vertical so
  that the point the person will hold faces the person (the paper keeps one fixed pose).
* Compliance: the robot opens only when the grasp frame has been pulled more than
  `pull_threshold_m` off where it came to rest at the hand-over pose (or, before it rests,
  `unsettled_pull_m` off its set-point) for `pull_hold_s` (the person has the object). A
  heavy object held off its centre leaves the arm short of the set-point at rest: that
  offset is the controller's, not a pull.
* Patience: with no pull within `patience_s` the object is carried back, set down where
  it was taken and released: failed, "the person did not take the object".
* Slip or drop: the finger width falling `slip_width_m` below its value after closing
  (or to nothing) while carrying is reported and ends the try.
* Another try: a try that ends with the object left on the table (slipped, missed,
  blocked, timed out on the approach) backs off, returns to the observation pose and,
  at rest there, raises `attempt`, the selector's cue for a fresh look; the next plan
  is the one tagged with that attempt. `max_attempts` tries in all (1: never again).
* Blocked on the way to the last grasp's pre-grasp: rise `detour_rise_m` over it and
  come straight down onto it, once.
* On to the next grasp (a pre-grasp not reached, a grasp blocked or missed and backed out
  of): back to the observation pose first, then to the next pre-grasp as a first try
  goes. The object is no obstacle to the controller (its grasp is planned against the
  scene without it): from a pre-grasp on one side straight to one on its other side went
  through it (Table 6 exploration, pear 53882: swept off the table, nine grasps then
  closed on nothing where it had been).

The arm's own measured state is the only feedback (no simulator ground truth).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import IntEnum, StrEnum
from typing import NamedTuple

import numpy as np

from handover_drake.gripper import FINGER_KP_N_PER_M, FORCE_LIMIT_N, PREGRASP_M, STROKE_M
from handover_drake.messages import Grasp, GraspResult, shared_when_copied
from handover_drake.rmp.leaves import rotation_error
from handover_drake.scenario import HANDOVER_XYZ, PERSON_XYZ

class Phase(StrEnum):
    """The handover's phases, in order (a str: "lift" == Phase.LIFT; the `phase` port carries the index)."""

    OBSERVE = "observe"
    APPROACH = "approach"
    GRASP = "grasp"
    LIFT = "lift"
    TRANSPORT = "transport"
    PRESENT = "present"
    RELEASE = "release"
    RETREAT = "retreat"
    DONE = "done"
    FAILED = "failed"


PHASES = tuple(Phase)

# Why a handover was stopped from outside (the supervisor's ``stop`` input carries the code; 0: go on).
STOP_REASONS = {1: "cancelled by the person", 2: "the face camera was lost", 3: "interrupted (Ctrl+C)"}


class Waypoint(IntEnum):
    """Where an approach is heading (`SupervisorState.waypoint`)."""

    PREGRASP = 0        # to the grasp's pre-grasp, `pregrasp_m` back along its approach
    GRASP = 1           # from the pre-grasp straight onto the grasp
    BACK_OUT = 2        # out of a blocked (or missed) grasp to its pre-grasp, then the next grasp
    OVER = 3            # above a pre-grasp, to come straight down onto it
    HOME = 4            # back to the observation pose from where a try stopped, before the next grasp


@dataclass(frozen=True)
class SupervisorConfig:
    handover_xyz: tuple[float, float, float] = HANDOVER_XYZ
    person_xyz: tuple[float, float, float] = PERSON_XYZ
    base_xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)     # the robot's base (`clear_of_person`)
    pregrasp_m: float = PREGRASP_M
    lift_m: float = 0.12
    retreat_m: float = 0.10
    waypoint_tolerance_m: float = 0.01
    goal_tolerance_m: float = 0.004
    close_short_m: float = 0.018             # a final approach stuck this far short along the approach (fingers
    close_lateral_m: float = 0.006           # on the table or the object) and this close across it still closes:
                                             # the 36 mm deep pads are round the object already
    goal_tolerance_deg: float = 3.0
    settled_speed_m_s: float = 0.01          # at a goal (grasp, hand-over, home)
    passing_speed_m_s: float = 0.08          # at a waypoint passed through (pre-grasp, lift, back-off)
    close_settle_s: float = 0.3
    min_hold_width_m: float = 0.0015         # fingers closer than this hold nothing (a knife blade is 3 mm)
    slip_width_m: float = 0.006
    pull_threshold_m: float = 0.012          # off where the arm came to rest at the hand-over pose
    unsettled_pull_m: float = 0.03           # off the set-point, before it has come to rest there
    pull_hold_s: float = 0.1
    patience_s: float = 12.0
    release_s: float = 0.6
    phase_timeout_s: float = 10.0
    stall_s: float = 1.5                 # no 3 mm of progress toward an approach set-point for this long:
    stall_progress_m: float = 0.003      # blocked, try the next grasp
    stall_speed_m_s: float = 0.03        # ... unless the gripper is moving faster than this
    detour_rise_m: float = 0.15          # the last grasp's pre-grasp blocked on the way (a finger against a
                                         # tall neighbour): rise this far above it, then come down onto it
    stop_after: str = ""              # "lift": stay holding after the lift (the stability protocol)
    max_attempts: int = 1             # tries at the request: after a grasp that slipped, missed or was blocked,
                                      # back to the observation pose for a new look and a new plan (the
                                      # diagram with perception sets the scenario's robot.grasp_attempts)
    finger_kp_n_per_m: float = FINGER_KP_N_PER_M   # the gripper's position gain (station): the width command
                                                   # sets the force
    grip_force_limit_n: float = FORCE_LIMIT_N      # the gripper's own limit on each pad's squeeze
    squeeze_at_any_opening: bool = True  # close with -4 F / kp (the full force at any opening), else with 0


@dataclass(frozen=True)
class _Seen:
    """What one decision sees: the time, the gripper's pose, speed and opening, the plan, the person's part."""

    t: float
    X_WG: np.ndarray
    speed_m_s: float
    width_m: float
    grasp: GraspResult | None
    person_part_W: np.ndarray | None
    q: object = None


@shared_when_copied
@dataclass(frozen=True)
class SupervisorState:
    phase: Phase = Phase.OBSERVE
    since_s: float = 0.0
    waypoint: Waypoint = Waypoint.PREGRASP
    X_WD: np.ndarray | None = None          # the set-point now
    q_D: np.ndarray | None = None           # the arm configuration reaching it (closed-form IK), the route hint
    width_command_m: float = STROKE_M
    grasp_width_m: float = 0.0
    X_WG_grasp: np.ndarray | None = None
    X_WG_lift: np.ndarray | None = None
    X_WG_handover: np.ndarray | None = None
    q_handover: np.ndarray | None = None    # the route hint there (`Presented.q`), None: the IK nearest the lift
    placing_back: bool = False
    planned: tuple[Grasp, ...] = ()         # the chosen grasp and the runners-up, tried in turn if blocked
    width_m: float = STROKE_M           # the fingers' opening at the last step
    grasp_index: int = 0
    detoured: bool = False                  # this grasp's pre-grasp was blocked once and approached from above
    best_gap_m: float = np.inf               # closest the grasp frame came to the set-point, and when
    best_since_s: float = 0.0
    notes: tuple[str, ...] = ()
    pull_since_s: float | None = None
    rest_W: np.ndarray | None = None         # where the grasp frame came to rest at the hand-over pose
    settled_since_s: float | None = None
    reason: str = ""
    attempt: int = 0                         # the try at the request (the plan it waits for has this attempt)
    retry: bool = False                      # backing off a failed try: then back to observe for another
    looking_again: bool = False              # returning to the observation pose for the next try


def _translated(X: np.ndarray, offset_W: np.ndarray) -> np.ndarray:
    Y = X.copy()
    Y[:3, 3] = Y[:3, 3] + offset_W
    return Y


def _yaw(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def clear_of_person(X: np.ndarray, handover_xyz, person_xyz, base_xyz=(0.0, 0.0, 0.0),
                    min_level: float = 0.3, max_back: float = 0.5) -> bool:
    """Whether a hand-over pose keeps the arm on the robot's side: a grasp from the side (its approach
    more than `min_level` level) has its fingers pointing neither back at the robot's base nor its palm at
    the person (cosine at least -`max_back` with each); a grasp from above always does. The wrist sits
    14-24 cm behind the grasp along the approach: a spray bottle held out with its palm toward the person
    put the wrist on their hand (the arm pushed off it, never arrived); fingers pointing back at the
    robot took the arm round the object, turning the bottle down into the table."""
    z = np.array(X[:2, 2], float)
    if np.linalg.norm(z) <= min_level:
        return True
    z /= np.linalg.norm(z)
    p = np.asarray(handover_xyz, float)[:2]
    out, toward = p - np.asarray(base_xyz, float)[:2], np.asarray(person_xyz, float)[:2] - p
    ok = True
    for direction in (out, toward):
        if np.linalg.norm(direction) > 1e-6:
            ok &= float(z @ direction) / float(np.linalg.norm(direction)) >= -max_back
    return bool(ok)


def handover_pose(X_WG: np.ndarray, p_W_person_part: np.ndarray | None, handover_xyz, person_xyz,
                  reachable=None, steps_deg: tuple[float, ...] = (0, 20, -20, 40, -40, 60, -60, 90, -90, 120, -120,
                                                                  150, -150, 180),
                  base_xyz=(0.0, 0.0, 0.0)) -> np.ndarray:
    """G_U: the grasp turned about the vertical so the person's part faces the person, at handover_xyz.

    The turns nearest that ideal first; of those that keep the arm on the robot's side (`clear_of_person`),
    the first `reachable(X) -> bool` (e.g. closed-form IK) passes; then any reachable one.
    """
    p_U = np.asarray(handover_xyz, float)
    toward = np.asarray(person_xyz, float) - p_U
    toward[2] = 0.0
    best = 0.0
    if p_W_person_part is not None and np.linalg.norm(toward) > 1e-6:
        r = np.asarray(p_W_person_part, float) - X_WG[:3, 3]          # grasp -> the person's part
        if np.hypot(r[0], r[1]) > 0.01:
            best = np.arctan2(toward[1], toward[0]) - np.arctan2(r[1], r[0])
    candidates = []
    for step in steps_deg:
        X = np.eye(4)
        X[:3, :3] = _yaw(best + np.radians(step)) @ X_WG[:3, :3]
        X[:3, 3] = p_U
        candidates.append(X)
    clear = [X for X in candidates if clear_of_person(X, handover_xyz, person_xyz, base_xyz)]
    if reachable is not None:
        for X in clear + candidates:
            if reachable(X):
                return X
    return clear[0] if clear else candidates[0]


def same_branch(q_a: np.ndarray, q_b: np.ndarray, max_rad: float = 1.5) -> bool:
    """No joint but the base and the last wrist turns more than `max_rad` between the two configurations
    (more is the arm turning over: elbow up to down, the wrist flipped)."""
    return bool(np.all(np.abs(np.asarray(q_a) - np.asarray(q_b))[1:5] <= max_rad))


def on_branch(ik, X_WD: np.ndarray, q: np.ndarray) -> bool:
    """`ik` reaches X_WD from q without the arm turning over."""
    q_D = ik(X_WD, q)
    return q_D is not None and same_branch(q_D, q)


class Presented(NamedTuple):
    """A grasp's hand-over pose G_U: whether the arm reaches it from the lift without turning over, and the
    arm configuration to lead it there by (the route hint; None when no route was checked)."""

    X_WG: np.ndarray
    from_lift: bool
    q: np.ndarray | None = None


def presented_pose(X_WG: np.ndarray, q_grasp: np.ndarray | None, p_W_person_part, ik,
                   config: SupervisorConfig, route=None) -> Presented:
    """G_U for a grasp, and whether the arm reaches it from the lift pose without turning over (and the lift
    pose from the grasp).

    The turn of `handover_pose` nearest the ideal that the arm reaches from the lift (on the grasp's
    IK branch, `same_branch`) and, given `route(q_from, q_to) -> q or None` (the turn of q_to whose
    straight joint route from q_from keeps the arm clear of itself, `reachability.free_route_turn`),
    along a route clear of the arm; when none does, the nearest any IK solution reaches (False).
    The controller's configuration attractor leads the arm along the straight joint route: a power
    drill's transport turned the wrist into the forearm that way and stood pressed on it for 10 s.
    """
    if ik is None:
        return Presented(handover_pose(X_WG, p_W_person_part, config.handover_xyz, config.person_xyz,
                                       base_xyz=config.base_xyz), True)
    lift = _translated(X_WG, np.array([0.0, 0.0, config.lift_m]))
    q_lift = ik(lift, q_grasp) if q_grasp is not None else None
    if q_lift is not None and not same_branch(q_lift, q_grasp):
        # The lift itself turns the arm over (its own branch's solution not clear of the arm, the nearest clear
        # one on another): the controller swings the held object across the workspace to get there (Table 6
        # exploration, a power drill 69400: shoulder 2.6 rad round, the housing pressed on the forearm for 10 s).
        q_lift = None
    if q_lift is not None:
        found = []                          # the route of the turn that passed (handover_pose falls back to the ideal)

        def from_lift(Y):
            q_D = ik(Y, q_lift)
            if q_D is None or not same_branch(q_D, q_lift):
                return False
            q_route = q_D if route is None else route(q_lift, q_D)
            if q_route is not None:
                found.append(q_route)
            return q_route is not None
        X = handover_pose(X_WG, p_W_person_part, config.handover_xyz, config.person_xyz, from_lift,
                          base_xyz=config.base_xyz)
        if found:
            return Presented(X, True, found[-1] if route is not None else None)
    reference = q_lift if q_lift is not None else q_grasp
    X = handover_pose(X_WG, p_W_person_part, config.handover_xyz, config.person_xyz,
                      None if reference is None else (lambda Y: ik(Y, reference) is not None),
                      base_xyz=config.base_xyz)
    return Presented(X, False)


HAND_SPHERES = ("hand", "forearm")     # the person's spheres that come to take the object


class HandoverSequence:
    """The supervisor's pure core: step(state, t, X_WG, speed, width, grasp) -> the next state; outputs
    are in the state (`systems/handover_supervisor.HandoverSupervisor` is its Drake shell)."""

    def __init__(self, X_WG_observe: np.ndarray, q_observe: np.ndarray, config: SupervisorConfig = SupervisorConfig(),
                 ik=None, route=None):
        """`ik(X_WG, q_reference) -> q or None`: the arm configuration for a set-point (None: unreachable);
        `route(q_from, q_to) -> q or None`: the turn of q_to whose straight joint route from q_from keeps
        the arm clear of itself (`presented_pose`; None: no route checked)."""
        self.config = config
        self.X_WG_observe = np.asarray(X_WG_observe, float)
        self.q_observe = np.asarray(q_observe, float)
        self.ik = ik
        self.route = route

    def initial_state(self) -> SupervisorState:
        return SupervisorState(X_WD=self.X_WG_observe.copy(), q_D=self.q_observe.copy())

    def step(self, s: SupervisorState, t: float, q: np.ndarray, X_WG: np.ndarray, speed_m_s: float, width_m: float,
             grasp: GraspResult | None, person_part_W: np.ndarray | None = None) -> SupervisorState:
        """One decision; when the set-point moves, its IK solution nearest the last one becomes the route hint."""
        new = self._decide(s, t, X_WG, speed_m_s, width_m, grasp, person_part_W, q)
        if new.X_WD is not s.X_WD and self.ik is not None:
            # The decision may name the branch (a grasp's pre-grasp on its planned branch).
            reference = new.q_D if new.q_D is not s.q_D and new.q_D is not None else s.q_D
            reference = reference if reference is not None else q
            if np.allclose(new.X_WD, self.X_WG_observe):
                q_D = self.q_observe.copy()
            else:
                q_D = self.ik(new.X_WD, reference)
            new = dataclasses.replace(new, q_D=q_D)
        return dataclasses.replace(new, width_m=width_m)

    def stop(self, s: SupervisorState, t: float, q: np.ndarray, X_WG: np.ndarray, code: int) -> SupervisorState:
        """Stop now, wherever the handover is (`STOP_REASONS[code]`): the arm held where it is, the gripper
        as it is (what it holds stays held). A finished handover stays finished."""
        if s.phase in (Phase.DONE, Phase.FAILED):
            return s
        reason = f"stopped: {STOP_REASONS.get(int(code), 'a stop was asked for')}"
        return self._go(s, t, Phase.FAILED, reason=reason, X_WD=np.asarray(X_WG, float).copy(),
                        q_D=np.asarray(q, float).copy())

    @staticmethod
    def obstacles(s: SupervisorState, scene: tuple, person: tuple) -> tuple:
        """What the controller keeps clear of: the grasp plan's scene spheres and the person's, but not the
        hand and forearm while the object is presented, released and the arm backs away (they come to take it)."""
        if s.phase in (Phase.PRESENT, Phase.RELEASE, Phase.RETREAT):
            person = tuple(o for o in person if o.name not in HAND_SPHERES)
        return tuple(scene) + tuple(person)

    def grip_force_n(self, s: SupervisorState) -> float:
        """Each pad's squeeze for the grasp being tried: the planner's, within the gripper's limit."""
        limit = self.config.grip_force_limit_n
        force = s.planned[s.grasp_index].grip_force_n if s.grasp_index < len(s.planned) else None
        return limit if force is None else float(min(force, limit))

    def full_squeeze_m(self) -> float:
        """The closing command: the full force at any opening (`station.full_squeeze_command_m`), or 0."""
        if not self.config.squeeze_at_any_opening:
            return 0.0
        return -4.0 * self.config.grip_force_limit_n / self.config.finger_kp_n_per_m

    def gripper_command(self, s: SupervisorState) -> float:
        """The opening to command. Closing, never more than the grip force's worth inside the last
        measured opening: the fingers' PD squeezes each pad with kp (commanded - actual) / 4 (the coupled
        fingers share the actuator's force), so the squeeze stays within `grip_force_n` whatever the
        target (a real 2F-85 takes the same number as its force setting)."""
        target = s.width_command_m
        force = self.grip_force_n(s)
        if target >= s.width_m or force >= self.config.grip_force_limit_n:
            return target                      # opening, or the gripper's own limit does it
        return float(max(target, s.width_m - 4.0 * force / self.config.finger_kp_n_per_m))

    def _go(self, state: SupervisorState, t: float, phase: Phase, **changes) -> SupervisorState:
        fields = {"waypoint": Waypoint.PREGRASP, "settled_since_s": None, "pull_since_s": None, "rest_W": None,
                  "best_gap_m": np.inf, "best_since_s": t, **changes}
        return dataclasses.replace(state, phase=phase, since_s=t, **fields)

    def _fail(self, state: SupervisorState, t: float, reason: str, holding: bool, X_WG: np.ndarray) -> SupervisorState:
        """Stop safely: holding the object, stay where the arm is; otherwise open, rise 5 cm and go home.

        With tries left (`max_attempts`), a failed grasp that left the object on the table (slipped,
        missed, blocked) is not the end: the arm backs off the same way, then looks again from the
        observation pose. Not after the person declined the object (it was put back), nor when the
        protocol stops after the lift."""
        if holding:
            return self._go(state, t, Phase.FAILED, reason=reason, X_WD=X_WG.copy())
        up = _translated(X_WG, np.array([0.0, 0.0, 0.05]))
        if self._can_look_again(state):
            note = f"try {state.attempt + 1}: {reason}; looking again"
            return self._go(dataclasses.replace(state, notes=state.notes + (note,)), t, Phase.RETREAT, retry=True,
                            width_command_m=STROKE_M, X_WD=up)
        return self._go(state, t, Phase.RETREAT, reason=reason, width_command_m=STROKE_M, X_WD=up)

    def _can_look_again(self, state: SupervisorState) -> bool:
        """A failed grasp leaves a try for a new look and a new plan (`max_attempts`; not when the protocol
        stops after the lift, nor while the object is put back)."""
        c = self.config
        return not c.stop_after and not state.placing_back and state.attempt + 1 < c.max_attempts

    def _start_approach(self, s: SupervisorState, t: float, index: int, person_part_W) -> SupervisorState:
        """Set up grasp `index` of the list: pre-grasp, lift and hand-over poses; go to its pre-grasp."""
        c = self.config
        planned = s.planned[index]
        X = planned.X_WG
        pre = self._pregrasp(X)
        lift = _translated(X, np.array([0.0, 0.0, c.lift_m]))
        q_grasp = None
        q_planned = planned.q
        q_pre = None
        if self.ik is not None:             # the route the set-points will take: pre-grasp, grasp (then lift)
            # On the planner's branch when it says which (an object by the base is reached wrist over).
            q_pre = self.ik(pre, self.q_observe if q_planned is None else q_planned)
            q_grasp = self.ik(X, q_pre) if q_pre is not None else None
        handover = presented_pose(X, q_grasp if q_grasp is not None else self.q_observe, person_part_W,
                                  self.ik, c, self.route)
        hint = {} if q_planned is None or q_pre is None else {"q_D": q_pre}
        opening = planned.opening_m
        return self._go(s, t, Phase.APPROACH, X_WD=pre, X_WG_grasp=X, X_WG_lift=lift, X_WG_handover=handover.X_WG,
                        q_handover=handover.q,
                        grasp_index=index, detoured=False,
                        width_command_m=STROKE_M if opening is None else opening, **hint)

    def _next_grasp(self, s: SupervisorState, t: float, note: str | None = None) -> SupervisorState:
        """On to the next grasp from where this try stopped, by way of the observation pose (`Waypoint.HOME`;
        the module docstring says why)."""
        notes = s.notes if note is None else s.notes + (note,)
        return self._go(dataclasses.replace(s, notes=notes), t, Phase.APPROACH, X_WD=self.X_WG_observe.copy(),
                        waypoint=Waypoint.HOME, width_command_m=STROKE_M)

    def _pregrasp(self, X_WG: np.ndarray) -> np.ndarray:
        """The grasp's pre-grasp: `pregrasp_m` back along its approach."""
        return _translated(X_WG, -self.config.pregrasp_m * X_WG[:3, 2])

    def _arrived(self, X_WG: np.ndarray, speed: float, X_WD: np.ndarray, tolerance_m: float,
                 passing: bool = False) -> bool:
        c = self.config
        angle = np.degrees(np.linalg.norm(rotation_error(X_WD[:3, :3], X_WG[:3, :3])))
        return (np.linalg.norm(X_WG[:3, 3] - X_WD[:3, 3]) <= tolerance_m
                and angle <= c.goal_tolerance_deg * (1.5 if passing else 1.0)
                and speed <= (c.passing_speed_m_s if passing else c.settled_speed_m_s))

    def _short_on_approach(self, X_WG: np.ndarray, X_WD: np.ndarray) -> bool:
        """Stopped just short of the grasp along its approach and on its line (the pads round the object)."""
        c = self.config
        error = X_WD[:3, 3] - X_WG[:3, 3]
        along = float(error @ X_WD[:3, 2])
        across = float(np.linalg.norm(error - along * X_WD[:3, 2]))
        angle = np.degrees(np.linalg.norm(rotation_error(X_WD[:3, :3], X_WG[:3, :3])))
        return -0.005 <= along <= c.close_short_m and across <= c.close_lateral_m and angle <= c.goal_tolerance_deg

    def _decide(self, s: SupervisorState, t: float, X_WG: np.ndarray, speed_m_s: float, width_m: float,
                grasp: GraspResult | None, person_part_W: np.ndarray | None, q=None) -> SupervisorState:
        """One decision: what holds in every phase (a slip, a timeout) first, then the phase's own step."""
        seen = _Seen(t, X_WG, speed_m_s, width_m, grasp, person_part_W, q)
        guarded = self._guard(s, seen)
        if guarded is not None:
            return guarded
        step = getattr(self, f"_on_{s.phase}", None)
        return s if step is None else step(s, seen)          # done / failed: hold the last set-point

    def _guard(self, s: SupervisorState, seen: "_Seen") -> SupervisorState | None:
        """A slip while carrying, a handover taken by turning, a timed-out approach or phase; else None."""
        c = self.config
        t, X_WG, width_m = seen.t, seen.X_WG, seen.width_m
        elapsed = t - s.since_s
        carrying = s.phase in (Phase.LIFT, Phase.TRANSPORT, Phase.PRESENT) \
            or (s.phase == Phase.APPROACH and s.placing_back)
        slipping = width_m < s.grasp_width_m - c.slip_width_m or width_m < c.min_hold_width_m
        if slipping and s.phase == Phase.PRESENT:
            # Held out to the person, the object turning in the fingers is the person taking it (a
            # round fruit rolls out of the pads as they pull): open for them; the episode's judge says
            # whether it ended in their hand.
            note = f"moved in the fingers at the handover pose ({width_m * 1000:.0f} mm): opened for the person"
            return self._go(dataclasses.replace(s, notes=s.notes + (note,)), t, Phase.RELEASE,
                            width_command_m=STROKE_M)
        if carrying and slipping:
            return self._fail(s, t, f"the object slipped or dropped during {s.phase} (finger width "
                                    f"{width_m * 1000:.0f} mm, held at {s.grasp_width_m * 1000:.0f} mm)", holding=False,
                              X_WG=X_WG)
        if (s.phase == Phase.APPROACH and elapsed > c.phase_timeout_s and not s.placing_back
                and s.grasp_index + 1 < len(s.planned)):
            note = f"grasp {s.grasp_index + 1}: approach timed out"
            if s.waypoint == Waypoint.HOME:                       # the way home timed out: the next grasp from here
                return self._start_approach(dataclasses.replace(s, notes=s.notes + (note,)), t, s.grasp_index + 1,
                                            seen.person_part_W)
            if s.waypoint != Waypoint.GRASP:                      # not at the object: on to the next grasp
                return self._next_grasp(s, t, note)
            back = self._pregrasp(s.X_WG_grasp)
            return self._go(dataclasses.replace(s, notes=s.notes + (note,)), t, Phase.APPROACH, X_WD=back,
                            waypoint=Waypoint.BACK_OUT)
        if s.phase in (Phase.APPROACH, Phase.LIFT, Phase.TRANSPORT, Phase.RETREAT) and elapsed > c.phase_timeout_s:
            # Stuck: stop where it is (a stuck retreat too: backing off again would only repeat it).
            return self._fail(s, t, s.reason or f"could not reach the {s.phase} pose in {c.phase_timeout_s:.0f} s",
                              holding=carrying or s.phase == Phase.RETREAT, X_WG=X_WG)
        return None

    def _on_observe(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        c = self.config
        t, X_WG, speed_m_s, grasp, person_part_W = seen.t, seen.X_WG, seen.speed_m_s, seen.grasp, seen.person_part_W
        elapsed = t - s.since_s
        if s.looking_again:
            # Back for another try: once at rest at the observation pose the camera sees the table
            # as at first, and perception is asked for attempt + 1.
            if self._arrived(X_WG, speed_m_s, s.X_WD, c.waypoint_tolerance_m):
                return dataclasses.replace(s, looking_again=False, attempt=s.attempt + 1, since_s=t)
            if elapsed > c.phase_timeout_s:
                return self._go(s, t, Phase.FAILED, reason="could not return to the observation pose to look again",
                                X_WD=X_WG.copy())
            return s
        if grasp is None or grasp.attempt != s.attempt:
            return s
        if not grasp.ok or grasp.grasp is None:
            return self._go(s, t, Phase.FAILED, reason=f"no grasp: {grasp.reason}")
        chosen = (grasp.grasp, *grasp.runners_up)
        s = dataclasses.replace(s, planned=chosen)
        return self._start_approach(s, t, 0, person_part_W)

    def _on_approach(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        c = self.config
        t, X_WG, speed_m_s, q, person_part_W = seen.t, seen.X_WG, seen.speed_m_s, seen.q, seen.person_part_W
        # Progress: toward the set-point in space, or toward its arm configuration (a big turn of the
        # wrist first may not bring the gripper any closer).
        gap = float(np.linalg.norm(X_WG[:3, 3] - s.X_WD[:3, 3]))
        if s.q_D is not None and q is not None:
            gap += 0.1 * float(np.linalg.norm(np.asarray(q) - s.q_D))
        if gap < s.best_gap_m - c.stall_progress_m:
            s = dataclasses.replace(s, best_gap_m=gap, best_since_s=t)
        elif speed_m_s > c.stall_speed_m_s:
            # On its way round something: not stuck (the phase timeout bounds it).
            s = dataclasses.replace(s, best_since_s=t)
        stalled = not s.placing_back and t - s.best_since_s > c.stall_s
        final = s.waypoint == Waypoint.GRASP
        target = s.X_WG_grasp if not s.placing_back else _translated(s.X_WG_grasp, np.array([0, 0, 0.003]))
        if s.waypoint == Waypoint.BACK_OUT:                  # backing out of a blocked approach, to its pre-grasp
            if self._arrived(X_WG, speed_m_s, s.X_WD, 2 * c.waypoint_tolerance_m, passing=True):
                return self._next_grasp(s, t)
            return s
        if s.waypoint == Waypoint.HOME:                  # back from a try that stopped: now the next grasp
            if self._arrived(X_WG, speed_m_s, s.X_WD, 2 * c.waypoint_tolerance_m, passing=True):
                return self._start_approach(s, t, s.grasp_index + 1, person_part_W)
            return s
        if s.waypoint == Waypoint.OVER:                  # over a pre-grasp: now straight down onto it
            if self._arrived(X_WG, speed_m_s, s.X_WD, 2 * c.waypoint_tolerance_m, passing=True):
                pre = self._pregrasp(s.X_WG_grasp)
                return dataclasses.replace(s, waypoint=Waypoint.PREGRASP, X_WD=pre, best_gap_m=np.inf, best_since_s=t)
            return s
        if not final:
            if self._arrived(X_WG, speed_m_s, s.X_WD, (2 if s.placing_back else 1) * c.waypoint_tolerance_m,
                             passing=True):
                return dataclasses.replace(s, waypoint=Waypoint.GRASP, X_WD=target, best_gap_m=np.inf,
                                           best_since_s=t)
            if stalled and s.grasp_index + 1 < len(s.planned):
                return self._next_grasp(s, t, f"pre-grasp {s.grasp_index + 1} not reached")
            if stalled and not s.detoured and not s.placing_back:
                # The last grasp: its pre-grasp is clear (the fingers stand over the grasp), the way
                # there is not. Rise over it and come down; the phase's clock starts again.
                note = f"pre-grasp {s.grasp_index + 1} blocked on the way: approached from above"
                return self._go(dataclasses.replace(s, notes=s.notes + (note,)), t, Phase.APPROACH,
                                X_WD=_translated(s.X_WD, np.array([0.0, 0.0, c.detour_rise_m])), waypoint=Waypoint.OVER,
                                detoured=True)
            return s
        close_enough = stalled and self._short_on_approach(X_WG, target)
        if close_enough or self._arrived(X_WG, speed_m_s, target, c.goal_tolerance_m * (3 if s.placing_back else 1)):
            if s.placing_back:
                return self._go(s, t, Phase.RELEASE, width_command_m=STROKE_M)
            return self._go(s, t, Phase.GRASP, width_command_m=self.full_squeeze_m())
        if stalled:
            note = f"grasp {s.grasp_index + 1} blocked {np.linalg.norm(X_WG[:3, 3] - target[:3, 3]) * 100:.1f} cm short"
            if s.grasp_index + 1 >= len(s.planned):
                return self._fail(dataclasses.replace(s, notes=s.notes + (note,)), t,
                                  f"every grasp was blocked on the approach ({len(s.planned)} tried)",
                                  holding=False, X_WG=X_WG)
            back = self._pregrasp(target)
            return dataclasses.replace(s, waypoint=Waypoint.BACK_OUT, X_WD=back, notes=s.notes + (note,),
                                       best_gap_m=np.inf, best_since_s=t)
        return s

    def _on_grasp(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        c = self.config
        t, X_WG, width_m = seen.t, seen.X_WG, seen.width_m
        elapsed = t - s.since_s
        if elapsed < c.close_settle_s:
            return s
        settled = s.settled_since_s
        if settled is None or abs(width_m - s.grasp_width_m) > 0.0005:
            return dataclasses.replace(s, settled_since_s=t, grasp_width_m=width_m)
        if t - settled < c.close_settle_s:
            return s
        if width_m < c.min_hold_width_m:
            note = f"grasp {s.grasp_index + 1} closed on nothing"
            # The object is not where the plan has it (pushed by a blocked approach, or seen wrong): the plan's
            # other grasps aim at the same place. A new look while a try is left; the next grasp only on the
            # last try (tuning e2e: each of the 4 episodes in 100 with a grasp that closed on nothing failed,
            # the runners-up closing on nothing up to 6 more times, pushing the object out of view).
            if s.grasp_index + 1 < len(s.planned) and not self._can_look_again(s):   # open, back out, the next
                back = self._pregrasp(s.X_WG_grasp)
                return self._go(dataclasses.replace(s, notes=s.notes + (note,)), t, Phase.APPROACH, X_WD=back,
                                width_command_m=STROKE_M, waypoint=Waypoint.BACK_OUT)
            return self._fail(dataclasses.replace(s, notes=s.notes + (note,)), t,
                              "the gripper closed on nothing (grasp missed)", holding=False, X_WG=X_WG)
        return self._go(s, t, Phase.LIFT, grasp_width_m=width_m, X_WD=s.X_WG_lift)

    def _on_lift(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        if self.config.stop_after == Phase.LIFT:
            return s
        if self._arrived(seen.X_WG, seen.speed_m_s, s.X_WD, 2 * self.config.waypoint_tolerance_m, passing=True):
            hint = {} if s.q_handover is None else {"q_D": s.q_handover}
            return self._go(s, seen.t, Phase.TRANSPORT, X_WD=s.X_WG_handover, **hint)
        return s

    def _on_transport(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        # At the hand-over pose, moving or not: a person who takes hold early (their pull keeps the
        # arm from settling) is felt from here on.
        if self._arrived(seen.X_WG, seen.speed_m_s, s.X_WD, self.config.waypoint_tolerance_m, passing=True):
            return self._go(s, seen.t, Phase.PRESENT)
        return s

    def _on_present(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        c = self.config
        t, X_WG, speed_m_s = seen.t, seen.X_WG, seen.speed_m_s
        elapsed = t - s.since_s
        if elapsed > c.patience_s:
            back = self._go(s, t, Phase.APPROACH, X_WD=s.X_WG_lift, placing_back=True,
                            reason=f"the person did not take the object within {c.patience_s:.0f} s; put back")
            return back
        if s.rest_W is None and speed_m_s <= c.settled_speed_m_s:
            s = dataclasses.replace(s, rest_W=X_WG[:3, 3].copy())
        if s.rest_W is not None:
            pulled = np.linalg.norm(X_WG[:3, 3] - s.rest_W) > c.pull_threshold_m
        else:
            pulled = np.linalg.norm(X_WG[:3, 3] - s.X_WD[:3, 3]) > c.unsettled_pull_m
        if not pulled:
            return dataclasses.replace(s, pull_since_s=None)
        since = s.pull_since_s if s.pull_since_s is not None else t
        if t - since >= c.pull_hold_s:
            return self._go(s, t, Phase.RELEASE, width_command_m=STROKE_M)
        return dataclasses.replace(s, pull_since_s=since)

    def _on_release(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        c = self.config
        t, X_WG, q = seen.t, seen.X_WG, seen.q
        elapsed = t - s.since_s
        if elapsed < c.release_s:
            return s
        back = _translated(X_WG, -c.retreat_m * X_WG[:3, 2])
        back[:3, :3] = s.X_WD[:3, :3]
        if self.ik is not None and q is not None and not on_branch(self.ik, back, q):
            # Backing out along the fingers is out of the arm's reach here, or only by turning the arm
            # over (a swing through the person): straight up instead, or else home.
            up = _translated(s.X_WD, np.array([0.0, 0.0, c.retreat_m]))
            back = up if on_branch(self.ik, up, q) else self.X_WG_observe.copy()
        return self._go(s, t, Phase.RETREAT, X_WD=back)

    def _on_retreat(self, s: SupervisorState, seen: "_Seen") -> SupervisorState:
        c = self.config
        t, X_WG, speed_m_s = seen.t, seen.X_WG, seen.speed_m_s
        # Backed away from the person (or off the table after a failure): the episode is over; the arm
        # goes on home in done / failed.
        if self._arrived(X_WG, speed_m_s, s.X_WD, 2 * c.waypoint_tolerance_m, passing=True):
            if s.retry:
                return self._go(s, t, Phase.OBSERVE, X_WD=self.X_WG_observe.copy(), retry=False, looking_again=True,
                                planned=(), grasp_index=0, grasp_width_m=0.0)
            return self._go(s, t, Phase.FAILED if s.reason else Phase.DONE, X_WD=self.X_WG_observe.copy())
        return s
