"""Grasp stability in physics (paper, Table 6): lift each object and hold it until it is still.

For each of the paper's 15 objects, 3 seeded trials with no part stated and 3 with a
part stated (the person holds its standard part: the robot grasps elsewhere; skipped,
as in the paper, for objects where a part makes no sense). Each trial renders the
object alone on the table at a random pose, selects it (the command and a heatmap on
it), plans with Algorithm 2, then runs the supervisor and the RMP controller through
approach, grasp and lift and holds for `hold_s` after the object stops moving.
Success: still in the gripper (both pads press it, off the table), still, and slipped
less than 1 cm: the object's point that sat between the pads when they closed has
moved less than 1 cm in the gripper frame (ground truth body poses and contact forces:
evaluation only).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

PAPER = {"no_part": 95.6, "part": 90.0}
TABLE_6_CLASSES = ("bowl", "cup", "flashlight", "banana", "power_drill", "mug", "chef_can", "screwdriver",
                   "scissors", "fish_can", "pear", "strawberry", "small_clamp", "medium_clamp", "large_clamp")
SLIP_LIMIT_M = 0.01
HELD_SQUEEZE_N = 1.0      # each pad presses the object at least this at the end: it is still between them


def trial_specs(trials: int = 3, classes=TABLE_6_CLASSES, seed: int = 0, scenario: str | None = None) -> list[dict]:
    """One spec per trial; `scenario`: a scenario file the trials run with (None: the shipped one)."""
    from handover_drake.evaluation.grasp_protocol import has_preference_parts
    from handover_drake.models.catalog import load_catalog

    catalog = load_catalog()
    specs = []
    for name in classes:
        for setting in ("no_part", "part"):
            if setting == "part" and not has_preference_parts(catalog.get(name)):
                continue
            for k in range(trials):
                specs.append({"class": name, "setting": setting, "seed": 50000 + 97 * seed + k,
                              **({"scenario": str(scenario)} if scenario else {})})
    return specs


def _scene(scenario, name: str, seed: int):
    scene = dataclasses.replace(scenario.scene, seed=seed, count=1, classes=[name], copies=0)
    return dataclasses.replace(scenario, scene=scene, objects=[]).validate()


def _plan_trial(spec: dict, scenario) -> tuple[dict, object, object]:
    """Stage 1: the object alone on the table, seen, selected and planned for. (result so far, the target's
    truth or None, the grasp result or None)."""
    from handover_drake.messages import ParsedCommand
    from handover_drake.models.catalog import load_catalog
    from handover_drake.perception.detector import CatalogDetector
    from handover_drake.perception.gaze import gaussian_heatmap
    from handover_drake.perception.segmentation import segment
    from handover_drake.person.scene_truth import camera_frame, objects_in_view
    from handover_drake.pipeline import select_and_plan
    from handover_drake.settings import intrinsics, planner_config

    cls = load_catalog().get(spec["class"])
    K = intrinsics(scenario)
    rgb, depth, labels, X_WC, station = camera_frame(scenario)
    truth = objects_in_view(station, labels)
    result = {"class": spec["class"], "setting": spec["setting"], "success": False}
    if not truth:
        return {**result, "reason": "object not in view"}, None, None
    target = truth[0]
    name = cls.name.replace("_", " ")
    command = ParsedCommand("", name) if spec["setting"] == "no_part" else \
        ParsedCommand("", name, cls.standard_part, "human")
    _, grasp = select_and_plan(segment(rgb, depth, K, X_WC), gaussian_heatmap(tuple(target.centroid), (K.width, K.height)),
                               command, CatalogDetector(), planner_config(scenario))
    result["planning_s"] = round(grasp.timing_s.get("total_s", 0.0), 3)
    if not grasp.ok:
        return {**result, "reason": f"no grasp: {grasp.reason}"}, target, None
    return result, target, grasp


@dataclass
class _Lifted:
    """What stage 2 saw: when it stopped, the object in the gripper once closed, since when it was still."""

    t: float = 0.0
    X_BO_closed: object = None
    still_since: float | None = None
    ever_arrived: bool = False


def _lift_and_hold(motion, simulator, body, gripper_body, recorder, hold_s: float, max_s: float) -> _Lifted:
    """Stage 2: approach, grasp and lift, then hold until the object has been still for `hold_s`."""
    from handover_drake.gripper import GRASP_FRAME_IN_TOOL0_M

    context = simulator.get_context()
    sup_context = motion.supervisor.GetMyContextFromRoot(context)
    poses_port = motion.diagram.GetOutputPort("body_poses")
    seen, previous = _Lifted(), None
    while seen.t < max_s:
        seen.t = round(seen.t + 0.05, 3)
        simulator.AdvanceTo(seen.t)
        state = motion.supervisor.state(sup_context)
        if state.phase in ("failed", "done", "retreat"):
            break
        poses = poses_port.Eval(context)
        X_WO, X_WB = poses[int(body.index())], poses[int(gripper_body.index())]
        recorder.observe(context, state.phase)
        if state.phase != "lift":
            continue
        if seen.X_BO_closed is None:
            seen.X_BO_closed = X_WB.inverse() @ X_WO
        p = X_WO.translation()
        moving = previous is not None and np.linalg.norm(p - previous) / 0.05 > 0.002
        previous = p
        tool0_D = state.X_WD[:3, 3] - GRASP_FRAME_IN_TOOL0_M * state.X_WD[:3, 2]
        arrived = np.linalg.norm(X_WB.translation() - tool0_D) < 0.02
        seen.ever_arrived |= bool(arrived)
        if moving or not arrived:
            seen.still_since = None
        elif seen.still_since is None:
            seen.still_since = seen.t
        elif seen.t - seen.still_since >= hold_s:
            break
    return seen


def _judge_hold(motion, context, body, gripper_body, seen: _Lifted, result: dict, squeeze_n: dict) -> dict:
    """Stage 3: still in the gripper (both pads press it with `squeeze_n`, off the table), still, and slipped
    less than 1 cm. Not the fingers' width: a 5 mm rim squeezed at 60 N closes them to 3 mm, where a width
    test counted a can held by its rim as dropped."""
    from handover_drake.gripper import GRASP_FRAME_IN_TOOL0_M

    state = motion.supervisor.state(motion.supervisor.GetMyContextFromRoot(context))
    if seen.X_BO_closed is None or state.phase != "lift":
        reason = state.reason or f"stopped in {state.phase}"
        if state.phase == "failed" and seen.ever_arrived and seen.X_BO_closed is not None and "lift pose" in reason:
            # The arm was there; what never stopped was the object turning or creeping in the pads.
            reason = f"still moving in the gripper after {seen.t:.0f} s (a slow slip)"
        return {**result, "reason": reason}
    poses = motion.diagram.GetOutputPort("body_poses").Eval(context)
    X_WO, X_WB = poses[int(body.index())], poses[int(gripper_body.index())]
    # Slip: how far the object's material point that sat between the pads at closing has moved in the
    # gripper (a swing about the pads' contact is not slip; sliding out of them is).
    # B is the gripper base (tool0); the grasp frame sits GRASP_FRAME_IN_TOOL0_M along its z.
    X_BO_closed = seen.X_BO_closed
    p_O = X_BO_closed.inverse() @ np.array([0.0, 0.0, GRASP_FRAME_IN_TOOL0_M])
    slip = float(np.linalg.norm((X_WB.inverse() @ X_WO) @ p_O - X_BO_closed @ p_O))
    lifted = X_WO.translation()[2] > 0.05
    width = motion.diagram.GetOutputPort("gripper.state").Eval(context)[0]
    held = min(squeeze_n.get("left", 0.0), squeeze_n.get("right", 0.0)) >= HELD_SQUEEZE_N
    result.update({"slip_m": round(slip, 4), "lifted": bool(lifted), "final_width_mm": round(width * 1000, 1)})
    result["success"] = bool(lifted and held and slip < SLIP_LIMIT_M and seen.still_since is not None)
    if not result["success"]:
        result["reason"] = ("dropped" if not lifted else "not between the pads" if not held
                            else f"slipped {slip * 100:.1f} cm" if slip >= SLIP_LIMIT_M else "did not settle")
    return result


def run_stability_trial(spec: dict, scenario=None, hold_s: float = 1.5, max_s: float = 30.0) -> dict:
    """One trial, in three stages (plan, lift and hold, judge); returns a JSON-able result."""
    from pydrake.systems.analysis import Simulator

    from handover_drake.diagram import build_motion_diagram
    from handover_drake.evaluation.episode import tried_grasp
    from handover_drake.evaluation.grasp_contacts import GripRecorder
    from handover_drake.evaluation.motion import report_from_loggers
    from handover_drake.gripper import GRASP_FRAME_IN_TOOL0_M
    from handover_drake.scenario import load_scenario
    from handover_drake.settings import supervisor_config

    scenario = _scene(scenario or load_scenario(), spec["class"], spec["seed"])
    result, target, grasp = _plan_trial(spec, scenario)
    if grasp is None:
        return result
    motion = build_motion_diagram(scenario, grasp, supervisor=supervisor_config(scenario, stop_after="lift"))
    plant = motion.station.plant
    body = plant.GetBodyByName("body", plant.GetModelInstanceByName(target.name))
    gripper_body = plant.GetBodyByName("gripper_base", motion.station.gripper)
    simulator = Simulator(motion.diagram)
    simulator.Initialize()
    recorder = GripRecorder.for_station(motion.station, body, GRASP_FRAME_IN_TOOL0_M)
    seen = _lift_and_hold(motion, simulator, body, gripper_body, recorder, hold_s, max_s)
    context = simulator.get_context()
    state = motion.supervisor.state(motion.supervisor.GetMyContextFromRoot(context))
    report = report_from_loggers(motion, context)
    result["contacts"] = recorder.finish(context)
    result.update({"final_phase": state.phase, "reason": state.reason, "sim_s": seen.t,
                   "pick_s": report.pick_s, "grasp_width_mm": round(state.grasp_width_m * 1000, 1),
                   "grip_force_n": round(motion.supervisor.core.grip_force_n(state), 1),
                   "grasp": tried_grasp(state),
                   "min_table_clearance_m": report.min_clearance_m["table"],
                   "peak_joint_speed_rad_s": report.peak_joint_speed_rad_s})
    return _judge_hold(motion, context, body, gripper_body, seen, result,
                       result["contacts"].get("at_end", {}).get("squeeze_n", {}))


def summarise(specs: list[dict], results: list[dict]) -> dict:
    success = {}
    for setting in ("no_part", "part"):
        values = [r["success"] for s, r in zip(specs, results) if s["setting"] == setting]
        success[setting] = round(float(np.mean(values)), 4) if values else None
    objects: dict[str, dict] = {}
    for s, r in zip(specs, results):
        entry = objects.setdefault(s["class"], {})
        ok, total = entry.get(s["setting"], (0, 0))
        entry[s["setting"]] = (ok + int(r["success"]), total + 1)
    return {"success": success, "paper": PAPER, "trials": len(results),
            "objects": {name: {k: f"{ok}/{total}" for k, (ok, total) in entry.items()}
                        for name, entry in objects.items()},
            "failures": [{**s, "reason": r.get("reason", "")} for s, r in zip(specs, results) if not r["success"]],
            "pick_s_median": round(float(np.median([r["pick_s"] for r in results if "pick_s" in r])), 3)
            if any("pick_s" in r for r in results) else None}


def stability_markdown(report: dict) -> str:
    s, p = report["success"], report["paper"]

    def pct(v):
        return "n/a" if v is None else f"{100 * v:.1f}%"
    lines = ["# Grasp stability (paper, Table 6), simulated", "",
             f"{report['trials']} trials: lift and hold until still; success = still in the gripper, slip < 1 cm.", "",
             "| | ours | paper |", "|---|---|---|",
             f"| no part specified | {pct(s['no_part'])} | {p['no_part']}% |",
             f"| part specified | {pct(s['part'])} | {p['part']}% |", "",
             "| object | no part | part |", "|---|---|---|"]
    for name, entry in report["objects"].items():
        lines.append(f"| {name} | {entry.get('no_part', '-')} | {entry.get('part', '-')} |")
    if report["failures"]:
        lines += ["", "Failures:", ""] + [f"- {f['class']} ({f['setting']}, seed {f['seed']}): {f['reason']}"
                                         for f in report["failures"]]
    return "\n".join(lines) + "\n"


def _trial_in_worker(spec: dict) -> dict:
    from handover_drake.scenario import load_scenario
    return run_stability_trial(spec, load_scenario(spec.get("scenario")))


def run_stability_protocol(out_dir, trials: int = 3, classes=TABLE_6_CLASSES, workers: int = 1,
                           progress: bool = True, seed: int = 0, scenario: str | None = None) -> dict:
    from pathlib import Path

    from handover_drake.evaluation.trials import run_trials

    specs = trial_specs(trials, classes, seed, scenario)
    results = run_trials(specs, _trial_in_worker, Path(out_dir) / "stability.trials.jsonl", workers, progress,
                         "stability")
    return summarise(specs, results)
