"""One simulated handover episode judged: build the Diagram, run it to the end, judge it, report it.

`run_episode` is what the demo and `evaluate --protocol e2e` run. An episode succeeds when
the requested object ends in the person's hand, the part the person holds was left free
by the robot's grasp, no robot sphere touched the table or the person, and the joint
limits and speed cap held. The judgement reads ground truth (evaluation only).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import asdict, dataclass, field

import numpy as np

from handover_drake.diagram import HandoverDiagram, HandoverRequest, build_handover_diagram
from handover_drake.episode import simulate_episode
from handover_drake.evaluation.grasp_contacts import GripRecorder, what_touches
from handover_drake.evaluation.grasp_protocol import grasp_contacts
from handover_drake.evaluation.motion import report_from_loggers
from handover_drake.evaluation.part_truth import PartSurfaces
from handover_drake.gripper import GRASP_FRAME_IN_TOOL0_M
from handover_drake.scenario import Scenario

IN_HAND_M = 0.03          # the object this close to where the hand holds it


@dataclass
class EpisodeResult:
    request: dict
    success: bool
    outcome: str                       # "handed over", or what went wrong
    phase: str
    selected: str | None
    selected_correct: bool
    grasp_ok: bool
    part_left_free: bool | None
    in_hand: bool
    clearance_ok: bool
    limits_held: bool
    stages_s: dict = field(default_factory=dict)       # selection, grasp prediction (wall); pick, handover (sim)
    motion: dict = field(default_factory=dict)
    wall_s: float = 0.0
    sim_s: float = 0.0
    notes: list = field(default_factory=list)
    grip_force_n: float | None = None  # each pad's squeeze on the grasp tried last
    grasp: dict = field(default_factory=dict)  # the grasp tried last: planned and closed widths, twist ratio
    attempts: int = 1                  # tries at the request (a failed grasp, a new look: 2)
    contacts: dict = field(default_factory=dict)  # per try: the pads' contacts at closing and the object's
                                                  # motion in the fingers (`evaluation/grasp_contacts.py`)

    def as_dict(self) -> dict:
        return asdict(self)


class EpisodeRecorder:
    """What the judge needs from while the episode ran, per try (an `episode.EpisodeObserver`): the
    requested object's true pose as the try's approach began (where the part left free is judged) and
    the pads' contacts and the object's motion in the fingers (`grasp_contacts.GripRecorder`)."""

    def __init__(self, handover: HandoverDiagram):
        self.handover = handover
        self.X_WO_per_try: dict[int, object] = {}
        self.grip_records: dict[str, dict] = {}
        self._grip = None
        if handover.target is not None:
            plant = handover.station.plant
            body = plant.GetBodyByName("body", plant.GetModelInstanceByName(handover.target))
            self._grip = GripRecorder.for_station(handover.station, body, GRASP_FRAME_IN_TOOL0_M)

    def observe(self, context, state) -> None:
        if self._grip is None:
            return
        self._grip.observe(context, state.phase, state.attempt)
        if state.phase == "approach" and state.attempt not in self.X_WO_per_try:
            self.X_WO_per_try[state.attempt] = target_pose(self.handover, context)

    def finish(self, context, state) -> None:
        if self._grip is not None:
            self._grip.finish(context, state.attempt)
            self.grip_records = {str(k): v for k, v in self._grip.records.items() if v}


def target_pose(handover: HandoverDiagram, context):
    """The requested object's true pose now (evaluation only)."""
    plant = handover.station.plant
    body = plant.GetBodyByName("body", plant.GetModelInstanceByName(handover.target))
    return handover.diagram.GetOutputPort("body_poses").Eval(context)[int(body.index())]



def in_persons_hand(plant, plant_context, body, model, hand) -> bool:
    """The person's hand (`model`, in state `hand`) holds `body` where it took hold of it and nothing else
    touches it: not standing on the table, leaning on a neighbour or still in the fingers. Its height is
    not the test: held out past the table's edge, a spray bottle held by its trigger hangs with its base
    below the table top (the base 3 cm above the table top, once asked here, failed such bottles handed over)."""
    if hand.mode != "hold" or hand.X_HO is None:
        return False
    X_WO = plant.EvalBodyPoseInWorld(plant_context, body).GetAsMatrix4()
    if np.linalg.norm((model.X_WH(hand) @ hand.X_HO)[:3, 3] - X_WO[:3, 3]) >= IN_HAND_M:
        return False
    return not what_touches(plant, plant_context, body)


def judge(handover: HandoverDiagram, context, wall_s: float, recorder: EpisodeRecorder) -> EpisodeResult:
    request = handover.request
    state = handover.supervisor.state(handover.supervisor.GetMyContextFromRoot(context))
    # The selection and its timing are the first look's (the tables' measure, on the frame the truth is
    # from); the part left free is judged on the last plan's grasp, the one that held.
    selection = handover.selector.first_selection(handover.selector.GetMyContextFromRoot(context))
    first_plan = handover.planner.first_result(handover.planner.GetMyContextFromRoot(context))
    grasp = handover.planner.GetOutputPort("grasp").Eval(handover.planner.GetMyContextFromRoot(context))
    truth = next(o for o in handover.view.objects if o.name == request.target)
    selected_correct = bool(selection.ok and selection.object_mask is not None
                            and (selection.object_mask & truth.mask).sum() > 0.5 * truth.mask.sum())
    part_free = None
    # The person's part must stay free, unless it is the whole object ("body" of a pear): nothing to leave.
    constrained = request.hold_part in truth.part_masks and request.hold_part != "body"
    if grasp.ok and grasp.grasp is not None and constrained:
        tried = (grasp.grasp, *grasp.runners_up)[min(state.grasp_index, len(grasp.runners_up))]
        placed = next(o for o in handover.station.objects if o.name == request.target)
        if state.attempt in recorder.X_WO_per_try:      # where it lay when this try's approach began
            placed = dataclasses.replace(placed, X_WO=recorder.X_WO_per_try[state.attempt])
        part_free = PartSurfaces.of(placed, handover.station.catalog).part_left_free(grasp_contacts(tried),
                                                                             request.hold_part)
    plant = handover.station.plant
    hand = handover.hand.hand_state(handover.hand.GetMyContextFromRoot(context))
    in_hand = in_persons_hand(plant, plant.GetMyContextFromRoot(context),
                              plant.GetBodyByName("body", plant.GetModelInstanceByName(request.target)),
                              handover.hand.model, hand)
    motion = report_from_loggers(handover, context)
    clearance_ok = motion.min_clearance_m["table"] > -0.002 and motion.min_clearance_m["person"] > 0.0
    limits = motion.joint_limits_held and motion.speed_cap_held
    success = bool(state.phase == "done" and in_hand and selected_correct and part_free is not False
                   and clearance_ok and limits)
    if success:
        outcome = "handed over"
    elif state.reason:
        outcome = state.reason
    elif not selected_correct:
        outcome = f"selected the wrong object ({selection.object_label})"
    elif not in_hand:
        outcome = "the object did not end in the person's hand"
    elif part_free is False:
        outcome = "the robot held the person's part"
    else:
        outcome = "clearance or limits violated"
    stages = episode_stages(selection, first_plan, motion)
    return EpisodeResult(asdict(request), success, outcome, state.phase, selection.object_label, selected_correct,
                         bool(grasp.ok), part_free, in_hand, bool(clearance_ok), bool(limits), stages,
                         motion.as_dict(), round(wall_s, 2), round(context.get_time(), 2), list(state.notes),
                         round(handover.supervisor.core.grip_force_n(state), 1) if state.planned else None,
                         tried_grasp(state), state.attempt + 1, dict(recorder.grip_records))


def episode_stages(selection, first_plan, motion) -> dict:
    """Each stage's time: the first look's selection and plan (wall), the pick and the handover (simulated)."""
    stages = {"selection_s": round(selection.compute_s, 3),
              "grasp_prediction_s": round(first_plan.timing_s.get("total_s", 0.0), 3),
              "pick_s": motion.pick_s, "handover_s": motion.handover_s}
    stages["perception_planning_s"] = round(stages["selection_s"] + stages["grasp_prediction_s"], 3)
    return stages


def tried_grasp(state) -> dict:
    """The grasp tried last, as planned (width, twist ratio) and as closed (the fingers' width), mm."""
    if not state.planned or state.grasp_index >= len(state.planned):
        return {}
    planned = state.planned[state.grasp_index]
    return {"index": state.grasp_index, "planned_width_mm": round(planned.width_m * 1000, 1),
            "closed_width_mm": round(state.grasp_width_m * 1000, 1) if state.grasp_width_m else None,
            "twist_ratio": None if planned.twist_ratio is None else round(planned.twist_ratio, 3),
            "load_ratio": None if planned.load_ratio is None else round(planned.load_ratio, 3),
            "arm_gap_mm": None if planned.arm_gap_m is None else round(planned.arm_gap_m * 1000, 1)}


def run_episode(scenario: Scenario, request: HandoverRequest | None = None, meshcat=None,
                realtime_rate: float = 0.0, progress=None, monitor=None,
                view=None, station=None) -> tuple[EpisodeResult, HandoverDiagram, object]:
    """`view`, `station`: the scenario's `render_view` and the station it was rendered on, where the caller has
    them (not rendered or built again)."""
    start = time.perf_counter()
    handover = build_handover_diagram(scenario, request, meshcat, monitor=monitor, view=view, station=station)
    recorder = EpisodeRecorder(handover)
    simulator = simulate_episode(handover, realtime_rate, progress, observers=(recorder,))
    result = judge(handover, simulator.get_context(), time.perf_counter() - start, recorder)
    return result, handover, simulator


def run_recorded(spec: dict, prepare, monitor=None) -> dict:
    """One protocol trial's record: `prepare()` -> (scenario, request, extra fields, the view the request was
    chosen from, the station it was rendered on), the episode run and judged (`run_episode`; its monitor page
    to `monitor`, a sink, if given); an episode that crashes is a failure on record, not a lost run."""
    try:
        scenario, request, extra, view, station = prepare()
        result, _, _ = run_episode(scenario, request, monitor=monitor, view=view, station=station)
        out = {**result.as_dict(), **extra}
    except Exception as error:
        out = {"success": False, "outcome": f"error: {type(error).__name__}: {error}", "stages_s": {},
               "request": {}, "motion": {}}
    out["spec"] = spec
    return out
