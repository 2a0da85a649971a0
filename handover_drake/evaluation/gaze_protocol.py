"""The paper's gaze experiments in simulation: Table 1 (`gaze`) and the error margin (`gaze-margin`).

`gaze`: 50 seeded scenes of 9 objects, 2 random targets each, 3 simulated
participants; each looks at the target for the length of an utterance while the
gaze module (Eq. 2-4 and the heatmap, the same `GazeSmoother` the `GazeHeatmap`
system wraps) turns the estimated rays into a heatmap. Metrics as in the paper:
SR (the object whose box holds the most heatmap mass is the target), MSE (here:
the mean over trials of the pixel distance from the gaze point to the target's
box, 0 when inside: the paper's values of about 1 px are distances, not squares),
and heatmap IoU.

`gaze-margin`: two identical objects side by side on the table, small (0.8 cm),
medium (3 cm) and large (9 cm wide along the line between them), the gap closing
from 10 cm in 0.25 cm steps; the smallest gap a participant still selects
correctly (>= 80% of trials at that gap and every wider one), per size.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import numpy as np

from handover_drake.models.catalog import load_catalog
from handover_drake.perception.gaze import GazeSmoother, chosen_by_gaze, heatmap_iou, miss_distance_px
from handover_drake.perception.segmentation import mask_box
from handover_drake.person.participants import (
    PARTICIPANTS,
    UTTERANCE_S,
    FixationTargets,
    GazeSimulator,
    ParticipantProfile,
)
from handover_drake.person.scene_truth import ObjectTruth, render_view
from handover_drake.scenario import Scenario, with_overrides
from handover_drake.settings import monitor_of

PAPER_TABLE_1 = {
    "participant_1": {"object_1": {"sr": 76.0, "mse_px": 0.55, "iou": 36.4}, "object_2": {"sr": 78.0, "mse_px": 1.64, "iou": 35.9}},
    "participant_2": {"object_1": {"sr": 94.0, "mse_px": 0.33, "iou": 39.6}, "object_2": {"sr": 88.0, "mse_px": 1.28, "iou": 37.3}},
    "participant_3": {"object_1": {"sr": 78.0, "mse_px": 1.28, "iou": 34.9}, "object_2": {"sr": 82.0, "mse_px": 1.47, "iou": 35.6}},
    "overall": {"sr": 83.0, "mse_px": 1.09, "iou": 36.6},
}
PAPER_MARGIN_CM = {"small": 3.75, "medium": 4.5, "large": 5.0}
MARGIN_SIZES_CM = {"small": (0.8, 0.8), "medium": (3.0, 9.0), "large": (9.0, 3.5)}   # (along, across)
def participants(noise_deg: float | None = None) -> list[ParticipantProfile]:
    return [p if noise_deg is None else p.with_error(noise_deg) for p in PARTICIPANTS]


def simulate_gaze(scenario: Scenario, objects: list[ObjectTruth], target: ObjectTruth, part: str | None,
                  profile: ParticipantProfile, seed: int, duration_s: float = UTTERANCE_S):
    """One participant looks at a target for `duration_s` while the gaze module smooths their rays.

    Returns (smoother, final state, valid samples, samples); the person sees the live gaze dot.
    """
    image_size = (scenario.camera.width, scenario.camera.height)
    others = np.array([o.centroid for o in objects if o.name != target.name]).reshape(-1, 2)
    targets = FixationTargets(target.pixels, target.part_pixels(part), others)
    frames = max(1, int(round(duration_s * scenario.gaze.rate_hz)))
    simulator = GazeSimulator(profile, monitor_of(scenario), image_size, scenario.user.head_position, targets,
                              alpha=scenario.gaze.alpha, rate_hz=scenario.gaze.rate_hz, seed=seed,
                              max_frames=frames)
    smoother = GazeSmoother(monitor_of(scenario), image_size, scenario.gaze.beta, scenario.gaze.sigma_px)
    state, valid, aim = smoother.initial_state(), 0, simulator.initial_aim()
    for k in range(frames):
        direction, head = simulator.frame(k, aim)
        state, hit = smoother.step(state, head, direction)
        valid += hit.ok
        aim = simulator.correct_aim(aim, k, smoother.pixel(state))   # the person sees the live dot
    return smoother, state, valid, frames


def run_gaze_trial(scenario: Scenario, objects: list[ObjectTruth], target: ObjectTruth, part: str | None,
                   profile: ParticipantProfile, seed: int, duration_s: float = UTTERANCE_S) -> dict:
    """One participant looks at one target for `duration_s`; the gaze module's verdict and metrics."""
    smoother, state, valid, frames = simulate_gaze(scenario, objects, target, part, profile, seed, duration_s)
    heatmap, pixel = smoother.heatmap(state), smoother.pixel(state)
    chosen = objects[chosen_by_gaze(heatmap, [o.box for o in objects])]
    has_pixel = bool(np.all(np.isfinite(pixel)))
    return {"target": target.name, "chosen": chosen.name, "success": chosen.name == target.name,
            "miss_px": miss_distance_px(pixel, target.box) if has_pixel else None,
            "iou": heatmap_iou(heatmap, target.box), "pixel": [round(float(x), 2) for x in pixel],
            "valid_samples": valid, "samples": frames}


def _summary(trials: list[dict]) -> dict:
    misses = [t["miss_px"] for t in trials if t["miss_px"] is not None]
    return {"sr": round(100.0 * np.mean([t["success"] for t in trials]), 2),
            "mse_px": round(float(np.mean(misses)) if misses else float("nan"), 3),
            "iou": round(100.0 * float(np.mean([t["iou"] for t in trials])), 2), "trials": len(trials)}


def _picks(view, scene_seed: int) -> list:
    """The scene's two targets (seeded)."""
    rng = np.random.default_rng(scene_seed)
    return [view.objects[k] for k in rng.choice(len(view.objects), size=min(2, len(view.objects)), replace=False)]


def run_gaze_scene(spec: dict, scenario: Scenario, noise_deg: float | None = None) -> dict:
    """One scene's trials (two targets x the participants): {"trials": [...]}."""
    catalog = load_catalog()
    s, scene_seed = spec["scene"], spec["scene_seed"]
    view = render_view(with_overrides(scenario, seed=scene_seed, count=9))
    trials = []
    for t_index, target in enumerate(_picks(view, scene_seed), start=1):
        part = catalog.get(target.class_name).standard_part
        for p_index, profile in enumerate(participants(noise_deg)):
            trial = run_gaze_trial(scenario, view.objects, target, part, profile,
                                   seed=int(scene_seed * 100 + t_index * 10 + p_index))
            trial.update(scene=s, scene_seed=scene_seed, object=t_index, participant=profile.name)
            trials.append(trial)
    return {"trials": trials}


def run_gaze_protocol(scenario: Scenario, scenes: int = 50, seed: int = 0, noise_deg: float | None = None,
                      progress: bool = True, out_dir: Path | None = None, workers: int = 1) -> tuple[dict, dict]:
    """Table 1 in simulation: every scene a trial (`run_gaze_scene`) on `run_trials`' engine, logged to
    OUT/gaze.trials.jsonl (resumed from there; no `out_dir`: a temporary folder). Returns (report, an example
    trial for the figure: the first scene's first target and participant)."""
    import functools

    from handover_drake.evaluation.trials import run_logged

    people = participants(noise_deg)
    specs = [{"scene": s, "scene_seed": seed * 10007 + s} for s in range(scenes)]
    run = functools.partial(run_gaze_scene, scenario=scenario, noise_deg=noise_deg)
    records = run_logged(specs, run, out_dir, "gaze", workers, progress)
    trials: list[dict] = [trial for record in records for trial in record.get("trials", [])]   # none in an error
    example = None
    if trials:                                   # the first trial's scene, target and participant
        first = trials[0]
        view = render_view(with_overrides(scenario, seed=first["scene_seed"], count=9))
        target = _picks(view, first["scene_seed"])[first["object"] - 1]
        example = {"view": view, "trial": first, "profile": next(p for p in people if p.name == first["participant"]),
                   "target": target, "part": load_catalog().get(target.class_name).standard_part}
    report = {"overall": _summary(trials), "participants": {}, "paper": PAPER_TABLE_1,
              "settings": {"scenes": scenes, "seed": seed, "noise_deg": noise_deg, "alpha": scenario.gaze.alpha,
                           "beta": scenario.gaze.beta, "sigma_px": scenario.gaze.sigma_px,
                           "utterance_s": UTTERANCE_S,
                           "participants": [dataclasses.asdict(p) for p in people]},
              "errors": sum("traceback" in r for r in records), "trials": trials}
    for profile in people:
        mine = [t for t in trials if t["participant"] == profile.name]
        report["participants"][profile.name] = {
            "object_1": _summary([t for t in mine if t["object"] == 1]),
            "object_2": _summary([t for t in mine if t["object"] == 2]), "all": _summary(mine)}
    return report, example


def gaze_markdown(report: dict) -> str:
    lines = ["# Gaze detection (paper Table 1), simulated", "",
             f"{report['overall']['trials']} gazes: {report['settings']['scenes']} scenes x 2 targets x "
             f"{len(report['participants'])} participants; noise "
             f"{report['settings']['noise_deg'] if report['settings']['noise_deg'] is not None else 'per profile'}.",
             "", "| | object | SR % | paper | MSE px | paper | IoU % | paper |", "|---|---|---|---|---|---|---|---|"]
    for name, rows in report["participants"].items():
        for key in ("object_1", "object_2"):
            ours, paper = rows[key], PAPER_TABLE_1.get(name, {}).get(key, {})
            lines.append(f"| {name} | {key[-1]} | {ours['sr']:.0f} | {paper.get('sr', '')} | {ours['mse_px']:.2f} | "
                         f"{paper.get('mse_px', '')} | {ours['iou']:.1f} | {paper.get('iou', '')} |")
    o, p = report["overall"], PAPER_TABLE_1["overall"]
    lines.append(f"| **overall** | | {o['sr']:.0f} | {p['sr']} | {o['mse_px']:.2f} | {p['mse_px']} | "
                 f"{o['iou']:.1f} | {p['iou']} |")
    lines += ["", "MSE: mean pixel distance from the gaze point to the target's box (0 inside). "
              "IoU: heatmap relative to its peak, values < 0.01 dropped, inside the box over the union's area."]
    return "\n".join(lines) + "\n"


def save_gaze_figure(path: Path, scenario: Scenario, example: dict) -> None:
    """The monitor image with the final heatmap, the target's box and the gaze point."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    view, trial = example["view"], example["trial"]
    image_size = (scenario.camera.width, scenario.camera.height)
    smoother = GazeSmoother(monitor_of(scenario), image_size, scenario.gaze.beta, scenario.gaze.sigma_px)
    state = np.array([trial["pixel"][0], trial["pixel"][1], 1.0, 1.0])
    heatmap = smoother.heatmap(state)
    fig, ax = plt.subplots(figsize=(8, 6))
    ax.imshow(view.rgb)
    ax.imshow(heatmap / heatmap.max(), cmap="inferno", alpha=0.45)
    for obj in view.objects:
        u0, v0, u1, v1 = obj.box
        colour = "lime" if obj.name == trial["target"] else ("red" if obj.name == trial["chosen"] else "white")
        ax.add_patch(plt.Rectangle((u0, v0), u1 - u0, v1 - v0, fill=False, color=colour, lw=1.5 if colour != "white" else 0.6))
    ax.plot(*trial["pixel"], "c+", ms=14, mew=2)
    ax.set_title(f"{example['profile'].name} looks at {trial['target']} (part: {example['part']}): "
                 f"{'success' if trial['success'] else 'chose ' + trial['chosen']}")
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- error margin


def _project(points_W: np.ndarray, X_WC, scenario: Scenario) -> np.ndarray:
    p_C = X_WC.inverse().multiply(points_W.T).T
    c = scenario.camera
    u = c.fx * p_C[:, 0] / p_C[:, 2] + (c.width - 1) / 2
    v = c.fy * p_C[:, 1] / p_C[:, 2] + (c.height - 1) / 2
    return np.column_stack([u, v])


def pair_on_table(scenario: Scenario, X_WC, X_WT, along_cm: float, across_cm: float, gap_cm: float,
                  angle_rad: float, offset_m: np.ndarray) -> list[ObjectTruth]:
    """Two identical flat rectangles `gap_cm` apart (surface to surface) as the camera sees them."""
    half_along, half_across = along_cm / 200.0, across_cm / 200.0
    axis = np.array([np.cos(angle_rad), np.sin(angle_rad)])
    normal = np.array([-axis[1], axis[0]])
    objects = []
    for k, side in enumerate((-1.0, 1.0)):
        centre = offset_m + side * (half_along + gap_cm / 200.0) * axis
        corners_T = [centre + sa * half_along * axis + sn * half_across * normal
                     for sa, sn in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        corners_W = np.array([X_WT.multiply(np.array([c[0], c[1], 0.0])) for c in corners_T])
        mask = np.zeros((scenario.camera.height, scenario.camera.width), np.uint8)
        cv2.fillPoly(mask, [np.round(_project(corners_W, X_WC, scenario)).astype(np.int32)], 1)
        mask = mask.astype(bool)
        objects.append(ObjectTruth(f"copy_{k}", "block", "grey", mask, mask_box(mask), {}))
    return objects


def run_margin_pair(spec: dict, scenario: Scenario, X_WC: np.ndarray, noise_deg: float | None = None) -> dict:
    """One trial of `run_margin_protocol`: one participant and one object size, the gap narrowed from 10 cm in
    0.25 cm steps until fewer than `threshold` of `trials_per_gap` looks pick the right one of the two.
    {"smallest_cm": the last gap that passed (None: not even 10 cm), "rates": {gap: success rate}}."""
    from pydrake.math import RigidTransform

    from handover_drake.station import table_pose

    camera, X_WT = RigidTransform(np.asarray(X_WC, float)), table_pose(scenario)
    along, across = MARGIN_SIZES_CM[spec["size"]]
    p_index, seed, trials_per_gap = spec["participant"], spec["seed"], spec["trials_per_gap"]
    profile = participants(noise_deg)[p_index]
    smallest, rates = None, {}
    for g_index, gap in enumerate(np.round(np.arange(10.0, 0.0, -0.25), 2)):
        rng = np.random.default_rng([seed, p_index, g_index, int(along * 10)])
        wins = 0
        for trial in range(trials_per_gap):
            pair = pair_on_table(scenario, camera, X_WT, along, across, gap, rng.choice([0.0, np.pi / 2]),
                                 rng.uniform(-0.05, 0.05, 2))
            result = run_gaze_trial(scenario, pair, pair[trial % 2], None, profile, seed=int(rng.integers(1 << 31)))
            wins += result["success"]
        rates[float(gap)] = wins / trials_per_gap
        if rates[float(gap)] < spec["threshold"]:
            break
        smallest = float(gap)
    return {"smallest_cm": smallest, "rates": rates}


def run_margin_protocol(scenario: Scenario, seed: int = 0, trials_per_gap: int = 10, noise_deg: float | None = None,
                        threshold: float = 0.8, progress: bool = True,
                        sizes: tuple[str, ...] = tuple(MARGIN_SIZES_CM), out_dir: Path | None = None,
                        workers: int = 1) -> dict:
    """Smallest gap (cm) at which each participant still selects the right one of two identical objects: each
    participant and size a trial (`run_margin_pair`) on `run_trials`' engine, logged to
    OUT/gaze-margin.trials.jsonl (resumed from there; no `out_dir`: a temporary folder)."""
    import functools

    from handover_drake.evaluation.trials import run_logged
    from handover_drake.station import build_holding_diagram

    diagram, _ = build_holding_diagram(with_overrides(scenario, seed=seed, count=1))
    X_WC = diagram.GetOutputPort("camera.X_WC").Eval(diagram.CreateDefaultContext()).GetAsMatrix4()
    people = participants(noise_deg)
    specs = [{"size": size, "participant": p_index, "seed": seed, "trials_per_gap": trials_per_gap,
              "threshold": threshold} for size in sizes for p_index in range(len(people))]
    run = functools.partial(run_margin_pair, scenario=scenario, X_WC=X_WC, noise_deg=noise_deg)
    records = run_logged(specs, run, out_dir, "gaze-margin", workers, progress)
    results: dict = {"min_gap_cm": {}, "per_participant_cm": {}, "success_by_gap": {}, "paper_cm": PAPER_MARGIN_CM,
                     "settings": {"seed": seed, "trials_per_gap": trials_per_gap, "threshold": threshold,
                                  "noise_deg": noise_deg, "sizes_cm": MARGIN_SIZES_CM},
                     "errors": sum("traceback" in r for r in records)}
    for size in sizes:
        results["per_participant_cm"][size], results["success_by_gap"][size] = {}, {}
        for spec, record in zip(specs, records):
            if spec["size"] == size and "traceback" not in record:
                name = people[spec["participant"]].name
                results["per_participant_cm"][size][name] = record["smallest_cm"]
                results["success_by_gap"][size][name] = {float(gap): rate for gap, rate in record["rates"].items()}
        values = [v for v in results["per_participant_cm"][size].values() if v is not None]
        results["min_gap_cm"][size] = round(float(np.mean(values)), 2) if len(values) == len(people) else None
    return results


def margin_markdown(results: dict) -> str:
    lines = ["# Gaze error margin, simulated", "",
             "Smallest surface-to-surface gap (cm) at which the target of two identical objects is still "
             f"selected in >= {results['settings']['threshold']:.0%} of trials, mean over participants "
             "(None: failed already at 10 cm).", "",
             "| size | object (along x across, cm) | ours | paper | per participant |", "|---|---|---|---|---|"]
    for size, value in results["min_gap_cm"].items():
        per = ", ".join(f"{v}" for v in results["per_participant_cm"][size].values())
        along, across = results["settings"]["sizes_cm"][size]
        lines.append(f"| {size} | {along} x {across} | {value} | {PAPER_MARGIN_CM[size]} | {per} |")
    return "\n".join(lines) + "\n"


def write_outputs(out: Path, name: str, report: dict, markdown: str) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / f"{name}.json").write_text(json.dumps(report, indent=1))
    (out / f"{name}.md").write_text(markdown)
