"""The paper's Grasp Generation experiment (Table 5) in simulation.

50 seeded scenes, 2 objects each, three settings per object:

* robot part stated ("grab the mug by the rim"): success if both contacts of the
  robot's grasp lie on that part;
* human part stated ("I will hold the handle"): success if the grasp keeps off the
  person's part (no contact or pad on it);
* none: success if the class's standard grasp area (where people hold it) is left
  free, the way the paper judges it.

Objects are drawn from classes whose standard grasp area is a distinct part (a
handle, a trigger, a rim): for a pear or a strawberry no part can be stated, and
the paper leaves them out of the part settings too.

The pipeline runs as in the Diagram (Algorithm 1 with the person's gaze on the
target, then Algorithm 2); success is judged on the ground-truth parts in 3D
(`part_truth.py`): the contacts' nearest true part surface for the robot's part,
no contact or pad centre within 1 cm of the person's (or the standard) part. The
image judge (contacts projected into the label image) is reported beside it: it
misjudges contacts the camera cannot see.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from handover_drake.evaluation.part_truth import PartSurfaces
from handover_drake.grasping.planner import hold_points
from handover_drake.images import project
from handover_drake.messages import ParsedCommand
from handover_drake.models.catalog import load_catalog
from handover_drake.perception.detector import CatalogDetector, shared_detector
from handover_drake.perception.gaze import gaussian_heatmap
from handover_drake.perception.segmentation import grown, segment
from handover_drake.person.scene_truth import camera_frame, objects_in_view
from handover_drake.pipeline import select_and_plan
from handover_drake.scenario import Scenario, with_overrides
from handover_drake.settings import intrinsics, planner_config

PAPER = {"robot_part": 0.92, "human_part": 0.92, "none": 0.76}
SETTINGS = ("robot_part", "human_part", "none")


def touches(pixels: np.ndarray, mask: np.ndarray, grow: int = 2) -> np.ndarray:
    """Per pixel: is it on the mask (within `grow` pixels)?"""
    near = grown(mask, grow)
    u = np.clip(np.round(pixels[:, 0]).astype(int), 0, mask.shape[1] - 1)
    v = np.clip(np.round(pixels[:, 1]).astype(int), 0, mask.shape[0] - 1)
    return near[v, u]


def grasp_contacts(grasp) -> np.ndarray:
    """The two finger contact points and the two pad centres of a grasp (W): `planner.hold_points`."""
    return hold_points([grasp])[0]


def choose_parts(cls) -> tuple[str, str]:
    """(robot part, human part): the person holds the standard part; the robot the tallest other part."""
    human = cls.standard_part
    others = sorted((p for p in cls.parts if p != human),
                    key=lambda p: cls.parts[p].aabb_max[2] - cls.parts[p].aabb_min[2], reverse=True)
    return (others[0] if others else human), human


def has_preference_parts(cls) -> bool:
    """Classes where stating a part makes sense: the standard grasp area is not the whole body
    (the paper leaves out pears and strawberries for the same reason)."""
    return cls.standard_part != "body" and len(cls.parts) >= 2


def scene_specs(scenes: int = 50, seed: int = 0) -> list[dict]:
    """One trial record a scene (its two objects' three settings): the unit `run_trials` runs, logs and resumes."""
    return [{"scene": s, "scene_seed": 30000 + seed * 10007 + s} for s in range(scenes)]


def run_grasp_scene(spec: dict, scenario: Scenario, detector: CatalogDetector | None = None) -> dict:
    """One scene's trials (`scene_specs`): {"trials": [...]}, each object's three settings planned and judged."""
    detector = detector or shared_detector()
    catalog = load_catalog()
    config = planner_config(scenario)
    K = intrinsics(scenario)
    s, scene_seed = spec["scene"], spec["scene_seed"]
    base = with_overrides(scenario, seed=scene_seed, count=9)
    rgb, depth, labels, X_WC, station = camera_frame(base)
    truth = objects_in_view(station, labels)
    placed = {o.name: o for o in station.objects}
    segmentation = segment(rgb, depth, K, X_WC)
    descriptions = detector.describe(segmentation)
    rng = np.random.default_rng(scene_seed)
    eligible = [o for o in truth if has_preference_parts(catalog.get(o.class_name))]
    trials = []
    for pick in rng.choice(len(eligible), size=min(2, len(eligible)), replace=False):
        target = eligible[pick]
        cls = catalog.get(target.class_name)
        robot_part, human_part = choose_parts(cls)
        surfaces = PartSurfaces.of(placed[target.name])
        heatmap = gaussian_heatmap(tuple(target.centroid), (K.width, K.height))
        name = cls.name.replace("_", " ")
        commands = {"robot_part": ParsedCommand("", name, robot_part, "robot"),
                    "human_part": ParsedCommand("", name, human_part, "human"),
                    "none": ParsedCommand("", name)}
        for setting, command in commands.items():
            _, result = select_and_plan(segmentation, heatmap, command, detector, config, descriptions)
            trial = {"scene": s, "object": target.name, "class": cls.name, "setting": setting,
                     "part": command.part, "planned": result.ok, "reason": result.reason,
                     "latency_s": round(result.timing_s.get("total_s", 0.0), 4)}
            success = image_success = False
            if result.ok:
                points = grasp_contacts(result.grasp)
                pixels = project(points, X_WC, K)
                if setting == "robot_part":
                    success = surfaces.grasp_on_part(points[:2], robot_part)
                    image_success = bool(touches(pixels[:2], target.part_masks[robot_part]).all())
                else:
                    part = human_part if setting == "human_part" else cls.standard_part
                    success = surfaces.part_left_free(points, part)
                    image_success = not bool(touches(pixels, target.part_masks[part]).any())
            trial["success"] = success
            trial["image_judge_success"] = image_success
            trials.append(trial)
    return {"trials": trials}


def run_grasp_protocol(scenario: Scenario, scenes: int = 50, seed: int = 0, progress: bool = True,
                       detector: CatalogDetector | None = None, out_dir: Path | None = None,
                       workers: int = 1) -> dict:
    """Table 5: every scene a trial (`run_grasp_scene`) on `run_trials`' engine (processes or Ray), logged to
    OUT/grasp-preference.trials.jsonl (resumed from there; no `out_dir`: a temporary folder)."""
    from handover_drake.evaluation.trials import run_logged

    run = functools.partial(run_grasp_scene, scenario=scenario, detector=detector)
    records = run_logged(scene_specs(scenes, seed), run, out_dir, "grasp-preference", workers, progress)
    trials = [trial for record in records for trial in record.get("trials", [])]     # an error record has none

    def rate(key: str, setting: str) -> float:
        return round(float(np.mean([t[key] for t in trials if t["setting"] == setting])), 4)

    success = {k: rate("success", k) for k in SETTINGS}
    latencies = [t["latency_s"] for t in trials if t["planned"]]
    return {"success": success, "image_judge_success": {k: rate("image_judge_success", k) for k in SETTINGS},
            "paper": PAPER, "trials": len(trials),
            "planned": {k: rate("planned", k) for k in SETTINGS},
            "latency_s": {"median": round(float(np.median(latencies)), 4) if latencies else None,
                          "p95": round(float(np.percentile(latencies, 95)), 4) if latencies else None},
            "settings": {"scenes": scenes, "seed": seed}, "errors": sum("traceback" in r for r in records),
            "per_trial": trials}


def grasp_markdown(report: dict) -> str:
    s, p, planned = report["success"], PAPER, report["planned"]
    image = report.get("image_judge_success", {})
    names = {"robot_part": "robot part stated", "human_part": "human part stated",
             "none": "none (standard area left free)"}
    rows = [f"| {names[k]} | {100 * s[k]:.0f}% | {100 * image.get(k, float('nan')):.0f}% | "
            f"{100 * planned[k]:.0f}% | {100 * p[k]:.0f}% |" for k in SETTINGS]
    return "\n".join([
        "# Grasp generation (paper Table 5), simulated", "",
        f"{report['settings']['scenes']} scenes x 2 objects x 3 settings = {report['trials']} plans. "
        "Success is judged on the true part surfaces in 3D (contacts on the robot's part; no contact or pad "
        "centre within 1 cm of the person's or the standard part); the image judge projects the contacts into "
        "the label image instead.", "",
        "| setting | success | image judge | planned | paper |", "|---|---|---|---|---|", *rows,
        "", f"Planning latency: median {report['latency_s']['median']} s, p95 {report['latency_s']['p95']} s.", ""])
