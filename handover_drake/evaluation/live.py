"""A live person's handover run and reported (the front end is `handover_drake/live.py`'s).

`run_live` simulates the handover Diagram with a `diagram.LivePerson` and `live_result` reports what
happened. The simulation does not know what the person wanted: the report names what the robot chose
(`selected_instance`, the model instance under the chosen object's mask, for the report only) and
leaves out what needs the person's wish (the right object, the part left free).
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

from handover_drake.diagram import HandoverDiagram, LivePerson, build_handover_diagram
from handover_drake.episode import MAX_EPISODE_S, simulate_episode
from handover_drake.scenario import Scenario

if TYPE_CHECKING:
    from handover_drake.monitor.picture_worker import ProcessPictures


@dataclass
class LiveResult:
    command: str                        # what the person said (the last utterance)
    success: bool                       # the robot's own view: done, and the presented object taken
    outcome: str
    phase: str
    selected: str | None                # the chosen object's class
    selected_instance: str | None       # its model instance in the scene, e.g. "obj1_mug"
    part: str | None
    holder: str | None
    grasp_ok: bool
    in_hand: bool
    clearance_ok: bool
    limits_held: bool
    stages_s: dict = field(default_factory=dict)
    motion: dict = field(default_factory=dict)
    gaze: dict = field(default_factory=dict)     # frames taken, faces found, the camera lost
    wall_s: float = 0.0
    sim_s: float = 0.0
    notes: list = field(default_factory=list)
    attempts: int = 1

    def as_dict(self) -> dict:
        return asdict(self)


def selected_instance(handover: HandoverDiagram, selection) -> str | None:
    """The model instance the selection's mask covers most, in the frame the monitor showed (report only)."""
    if not selection.ok or selection.object_mask is None:
        return None
    overlaps = [((selection.object_mask & o.mask).sum(), o.name) for o in handover.view.objects]
    best = max(overlaps, default=(0, None))
    return best[1] if best[0] > 0 else None


def live_result(handover: HandoverDiagram, context, wall_s: float) -> LiveResult:
    from handover_drake.evaluation.episode import episode_stages, in_persons_hand
    from handover_drake.evaluation.motion import report_from_loggers

    def output(system, port):
        return system.GetOutputPort(port).Eval(system.GetMyContextFromRoot(context))

    state = handover.supervisor.state(handover.supervisor.GetMyContextFromRoot(context))
    selection = handover.selector.first_selection(handover.selector.GetMyContextFromRoot(context))
    first_plan = handover.planner.first_result(handover.planner.GetMyContextFromRoot(context))
    grasp = output(handover.planner, "grasp")
    hand_context = handover.hand.GetMyContextFromRoot(context)
    hand = handover.hand.hand_state(hand_context)
    plant = handover.station.plant
    in_hand = in_persons_hand(plant, plant.GetMyContextFromRoot(context),
                              plant.get_body(handover.hand.body_index_in(hand_context)),
                              handover.hand.model_in(hand_context), hand)
    motion = report_from_loggers(handover, context)
    clearance_ok = motion.min_clearance_m["table"] > -0.002 and motion.min_clearance_m["person"] > 0.0
    limits = motion.joint_limits_held and motion.speed_cap_held
    live = handover.user
    counts = live.camera.GetMyContextFromRoot(context).get_discrete_state(0).get_value()
    lost = bool(output(live.camera, "camera_lost")[0])
    said = output(live.command, "utterance")
    success = bool(state.phase == "done" and in_hand and clearance_ok and limits)
    if success:
        outcome = "handed over"
    elif state.reason:
        outcome = state.reason
    elif not said:
        outcome = "no command was heard"
    elif not selection.ok:
        outcome = f"nothing selected: {selection.reason}"
    elif not in_hand:
        outcome = "the object did not end in the person's hand"
    else:
        outcome = "clearance or limits violated"
    stages = episode_stages(selection, first_plan, motion)
    gaze = {"frames": int(counts[0]), "camera_lost": lost, "source": live.camera.source.name,
            "face_found_last": bool(output(live.estimator, "face_found")[0])}
    return LiveResult(said, success, outcome, state.phase, selection.object_label, selected_instance(handover, selection),
                      selection.part, None if selection.holder is None else str(selection.holder), bool(grasp.ok),
                      in_hand, bool(clearance_ok), bool(limits), stages, motion.as_dict(), gaze, round(wall_s, 2),
                      round(context.get_time(), 2), list(state.notes), state.attempt + 1)


def run_live(scenario: Scenario, person: LivePerson, meshcat=None, realtime_rate: float = 0.0, progress=None,
             max_s: float = MAX_EPISODE_S, monitor=None,
             picture_process: bool | ProcessPictures = False) -> tuple[LiveResult, HandoverDiagram, object]:
    """Build the handover Diagram with the live person (and the monitor page's publisher to `monitor`, its
    pictures made in a process of their own with `picture_process`: True, or one started ahead,
    `add_monitor_page`; closed here either way), run it to its end, report it. A first Ctrl+C stops the
    handover (the arm held) and the run is reported."""
    from handover_drake.systems.stop_switch import INTERRUPTED

    start = time.perf_counter()
    handover = build_handover_diagram(scenario, meshcat=meshcat, person=person, monitor=monitor,
                                      picture_process=picture_process)
    try:
        simulator = simulate_episode(handover, realtime_rate, progress, max_s,
                                     on_interrupt=lambda: handover.user.stop.request(INTERRUPTED))
    finally:
        handover.user.estimator.close()
        person.frames.close()
        # The publisher closes its picture worker; one started ahead that no page took is closed here.
        pictures = handover.publisher if handover.publisher is not None else \
            None if isinstance(picture_process, bool) else picture_process
        closing = [person.gaze] + ([] if pictures is None else [pictures])
        with ThreadPoolExecutor(len(closing)) as pool:     # the worker processes exit side by side
            list(pool.map(lambda part: part.close(), closing))
    return live_result(handover, simulator.get_context(), time.perf_counter() - start), handover, simulator
