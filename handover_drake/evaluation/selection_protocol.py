"""The paper's Object Selection experiment (Tables 3 and 4) in simulation, and the detector's own scores.

50 seeded scenes of 9 objects, each with copies of one class in other colours
(the paper's hard case); the target is one of the copies. Three settings:

* language only: the detector's best box for the class name (no colour word, as
  "give me the flashlight");
* gaze only: a simulated participant looks at the target, the heatmap picks among
  all instances;
* both: the detector's candidates for the name, the heatmap picks among them.

Gaze settings run each of the three participants. Success: the chosen instance's
mask overlaps the target's true mask with IoU >= 0.5. Independent two-proportion
z-tests as in Table 4. The detector is also scored per class (precision, recall)
and by mask IoU against the label image, over every object in the scenes.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np

from handover_drake.evaluation.gaze_protocol import participants, simulate_gaze
from handover_drake.messages import ParsedCommand
from handover_drake.models.catalog import load_catalog
from handover_drake.perception.detector import CatalogDetector, shared_detector
from handover_drake.perception.segmentation import segment
from handover_drake.perception.selection import select_object
from handover_drake.person.participants import UTTERANCE_S
from handover_drake.person.scene_truth import ObjectTruth, camera_frame, objects_in_view
from handover_drake.scenario import Scenario, with_overrides
from handover_drake.settings import intrinsics

PAPER = {"language": 48.0, "gaze": 82.67, "both": 96.23,
         "z_tests": {"gaze_vs_both": -3.06, "language_vs_both": -5.94}, "z_critical_5pct": -1.645}


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / union) if union else 0.0


def two_proportion_z(successes_a: int, n_a: int, successes_b: int, n_b: int) -> float:
    """Independent (pooled) two-proportion z statistic of p_a - p_b."""
    p = (successes_a + successes_b) / (n_a + n_b)
    se = math.sqrt(max(p * (1 - p) * (1 / n_a + 1 / n_b), 1e-12))
    return (successes_a / n_a - successes_b / n_b) / se


def gaze_heatmap(scenario: Scenario, objects: list[ObjectTruth], target: ObjectTruth, part: str | None,
                 profile, seed: int) -> np.ndarray:
    """The heatmap a simulated participant's gaze leaves after an utterance."""
    smoother, state, _, _ = simulate_gaze(scenario, objects, target, part, profile, seed, UTTERANCE_S)
    return smoother.heatmap(state)


def _chosen_is(selection, segmentation, target: ObjectTruth) -> bool:
    if not selection.ok or selection.object_mask is None:
        return False
    return iou(selection.object_mask, target.mask) >= 0.5


def scene_specs(scenes: int = 50, seed: int = 0) -> list[dict]:
    """One trial record a scene (the detector on its objects, the three selections for each participant)."""
    return [{"scene": s, "scene_seed": 20000 + seed * 10007 + s} for s in range(scenes)]


def _detector_counts(detector, segmentation, descriptions, truth) -> dict[str, list[int]]:
    """Per class in view: [true positives, false positives, false negatives] of the detector by the class name."""
    counts = {}
    for cls in sorted({o.class_name for o in truth}):
        found = detector.detect(segmentation, cls.replace("_", " "), descriptions)
        hits = set()
        tp = fp = 0
        for detection in found:
            match = [k for k, o in enumerate(truth) if o.class_name == cls
                     and iou(segmentation.instances[detection.instance].mask, o.mask) >= 0.5]
            if match and match[0] not in hits:
                tp += 1
                hits.add(match[0])
            else:
                fp += 1
        counts[cls] = [tp, fp, sum(1 for o in truth if o.class_name == cls) - len(hits)]
    return counts


def run_selection_scene(spec: dict, scenario: Scenario, noise_deg: float | None = None, copies: int = 1,
                        detector: CatalogDetector | None = None) -> dict:
    """One scene (`scene_specs`): the detector's counts and mask IoUs, and a trial per participant."""
    detector = detector or shared_detector()
    catalog = load_catalog()
    s, scene_seed = spec["scene"], spec["scene_seed"]
    base = with_overrides(scenario, seed=scene_seed, count=9)
    base = dataclasses.replace(base, scene=dataclasses.replace(base.scene, copies=copies))
    rgb, depth, labels, X_WC, station = camera_frame(base)
    truth = objects_in_view(station, labels)
    segmentation = segment(rgb, depth, intrinsics(base), X_WC)
    descriptions = detector.describe(segmentation)
    mask_ious = [max((iou(inst.mask, obj.mask) for inst in segmentation.instances), default=0.0) for obj in truth]
    # The target: one of the copies of the repeated class.
    classes = [o.class_name for o in truth]
    repeated = [o for o in truth if classes.count(o.class_name) > 1]
    rng = np.random.default_rng(scene_seed)
    target = (repeated or truth)[rng.integers(len(repeated or truth))]
    name = target.class_name.replace("_", " ")
    part = catalog.get(target.class_name).standard_part
    words = ParsedCommand(f"give me the {name}", name)
    language = _chosen_is(select_object(segmentation, None, words, detector, descriptions), segmentation, target)
    trials = []
    for p_index, profile in enumerate(participants(noise_deg)):
        heatmap = gaze_heatmap(base, truth, target, part, profile, seed=scene_seed * 10 + p_index)
        gaze = select_object(segmentation, heatmap, ParsedCommand("", None), detector, descriptions)
        both = select_object(segmentation, heatmap, words, detector, descriptions)
        trials.append({"scene": s, "scene_seed": scene_seed, "target": target.name, "colour": target.colour,
                       "participant": profile.name, "language": language,
                       "gaze": _chosen_is(gaze, segmentation, target), "both": _chosen_is(both, segmentation, target)})
    return {"language": language, "mask_ious": [float(v) for v in mask_ious],
            "per_class": _detector_counts(detector, segmentation, descriptions, truth), "trials": trials}


def run_selection_protocol(scenario: Scenario, scenes: int = 50, seed: int = 0, noise_deg: float | None = None,
                           copies: int = 1, progress: bool = True, detector: CatalogDetector | None = None,
                           out_dir: Path | None = None, workers: int = 1) -> dict:
    """Tables 3-4: every scene a trial (`run_selection_scene`) on `run_trials`' engine, logged to
    OUT/selection.trials.jsonl (resumed from there; no `out_dir`: a temporary folder)."""
    from handover_drake.evaluation.trials import run_logged

    run = functools.partial(run_selection_scene, scenario=scenario, noise_deg=noise_deg, copies=copies,
                            detector=detector)
    records = run_logged(scene_specs(scenes, seed), run, out_dir, "selection", workers, progress)
    results = {"language": [], "gaze": [], "both": []}
    per_class: dict[str, list[int]] = {}
    mask_ious, trials = [], []
    for record in records:
        if "traceback" in record:                # a scene that failed twice: counted in the report, not judged
            continue
        mask_ious += record["mask_ious"]
        for cls, counts in record["per_class"].items():
            total = per_class.setdefault(cls, [0, 0, 0])
            for k in range(3):
                total[k] += counts[k]
        results["language"].append(record["language"])
        for trial in record["trials"]:
            results["gaze"].append(trial["gaze"])
            results["both"].append(trial["both"])
        trials += record["trials"]
    n = {k: len(v) for k, v in results.items()}
    wins = {k: int(sum(v)) for k, v in results.items()}
    accuracy = {k: round(100.0 * wins[k] / max(n[k], 1), 2) for k in results}
    detector_report = {
        "per_class": {c: {"precision": round(tp / max(tp + fp, 1), 3), "recall": round(tp / max(tp + fn, 1), 3),
                          "tp": tp, "fp": fp, "fn": fn} for c, (tp, fp, fn) in sorted(per_class.items())},
        "mask_iou_mean": round(float(np.mean(mask_ious)), 3), "mask_iou_median": round(float(np.median(mask_ious)), 3),
        "objects": len(mask_ious)}
    totals = np.array(list(per_class.values())).sum(axis=0)
    detector_report["precision"] = round(float(totals[0] / max(totals[0] + totals[1], 1)), 3)
    detector_report["recall"] = round(float(totals[0] / max(totals[0] + totals[2], 1)), 3)
    return {"accuracy": accuracy, "trials": n,
            "z_tests": {"gaze_vs_both": round(two_proportion_z(wins["gaze"], n["gaze"], wins["both"], n["both"]), 3),
                        "language_vs_both": round(two_proportion_z(wins["language"], n["language"], wins["both"],
                                                                   n["both"]), 3),
                        "z_critical_5pct": -1.645},
            "detector": detector_report, "paper": PAPER,
            "settings": {"scenes": scenes, "seed": seed, "noise_deg": noise_deg, "copies": copies},
            "errors": sum("traceback" in r for r in records),
            "per_trial": trials}


def selection_markdown(report: dict) -> str:
    a, z, d = report["accuracy"], report["z_tests"], report["detector"]
    lines = ["# Object selection (paper Tables 3 and 4), simulated", "",
             f"{report['settings']['scenes']} scenes with copies of one class in other colours; the target is a "
             f"copy. Trials: language {report['trials']['language']}, gaze and both {report['trials']['gaze']} "
             "(3 participants).", "",
             "| setting | ours | paper |", "|---|---|---|",
             f"| language only | {a['language']:.2f}% | {PAPER['language']}% |",
             f"| gaze only | {a['gaze']:.2f}% | {PAPER['gaze']}% |",
             f"| gaze + language | {a['both']:.2f}% | {PAPER['both']}% |", "",
             "| independent z-test | ours | paper | critical (5%) |", "|---|---|---|---|",
             f"| gaze vs gaze + language | {z['gaze_vs_both']:.2f} | {PAPER['z_tests']['gaze_vs_both']} | -1.645 |",
             f"| language vs gaze + language | {z['language_vs_both']:.2f} | {PAPER['z_tests']['language_vs_both']} | -1.645 |",
             "", f"Detector over {d['objects']} objects: precision {d['precision']:.3f}, recall {d['recall']:.3f}, "
             f"instance mask IoU mean {d['mask_iou_mean']:.3f} (median {d['mask_iou_median']:.3f}).", "",
             "| class | precision | recall |", "|---|---|---|"]
    for cls, row in d["per_class"].items():
        lines.append(f"| {cls} | {row['precision']:.2f} | {row['recall']:.2f} |")
    return "\n".join(lines) + "\n"
