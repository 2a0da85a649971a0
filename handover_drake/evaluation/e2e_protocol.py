"""The whole handover, end to end (paper, Algorithm 3 and Table 7), over seeded scenes.

50 scenes x 2 requests: in each scene two objects in view are asked for by a simulated
participant (the three profiles in turn), who looks at it while saying a command; for
objects with parts, the command says which part the person will hold. Each episode is
the full Diagram (`evaluation.episode.run_episode`), judged on ground truth. Per-episode results
go to DIR/e2e.trials.jsonl as they finish (an interrupted run resumes), `workers`
processes run episodes in parallel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

PAPER_TABLE_7_S = {"selection": 4.0, "selection_with_part": 7.0, "grasp_prediction": 17.0,
                   "grasp_prediction_with_hands": 32.0, "pick": 5.0, "handover": 14.0}
PARTICIPANT_NAMES = ("participant_1", "participant_2", "participant_3")


def episode_specs(scenes: int = 50, requests: int = 2, seed: int = 0, scenario: str | None = None) -> list[dict]:
    extra = {"scenario": str(scenario)} if scenario else {}
    return [{"scene_seed": 70000 + 1009 * seed + s, "request": k, **extra}
            for s in range(scenes) for k in range(requests)]


def request_for(spec: dict, view):
    """The seeded request of an episode: which object, what is said, which part the person holds."""
    from handover_drake.diagram import HandoverRequest
    from handover_drake.evaluation.grasp_protocol import has_preference_parts
    from handover_drake.models.catalog import load_catalog

    catalog = load_catalog()
    rng = np.random.default_rng(spec["scene_seed"])
    order = rng.permutation(len(view.objects))
    target = view.objects[int(order[spec["request"] % len(order)])]
    cls = catalog.get(target.class_name)
    name = cls.name.replace("_", " ")
    participant = PARTICIPANT_NAMES[(spec["scene_seed"] + spec["request"]) % len(PARTICIPANT_NAMES)]
    if has_preference_parts(cls):
        command = f"Hand me the {name}, I want to hold the {cls.standard_part}."
    else:
        command = f"Please give me the {name}."
    return HandoverRequest(command, target.name, cls.standard_part, True, participant,
                           spec["scene_seed"] * 10 + spec["request"])


def run_e2e_episode(spec: dict, monitor_dir: str | None = None) -> dict:
    """One episode's record; with `monitor_dir`, its monitor page kept in ``monitor_dir/<scene>_<request>``
    (`monitor.recording`; replay with `live --replay`)."""
    from handover_drake.evaluation.episode import run_recorded
    from handover_drake.person.scene_truth import render_view
    from handover_drake.scenario import load_scenario, with_overrides
    from handover_drake.station import build_station

    scenario = with_overrides(load_scenario(spec.get("scenario")), seed=spec["scene_seed"])
    recorder = None
    if monitor_dir is not None:
        from handover_drake.monitor.recording import MonitorRecorder
        recorder = MonitorRecorder(Path(monitor_dir) / f"{spec['scene_seed']}_{spec['request']}")

    def prepare():
        station = build_station(scenario)
        view = render_view(scenario, station)
        return scenario, request_for(spec, view), {}, view, station
    try:
        return run_recorded(spec, prepare, recorder)
    finally:
        if recorder is not None:
            recorder.close()


def summarise(results: list[dict]) -> dict:
    done = [r for r in results if r.get("stages_s")]

    def median(key):
        values = [r["stages_s"][key] for r in done if key in r["stages_s"]]
        return round(float(np.median(values)), 3) if values else None

    def p95(key):
        values = [r["stages_s"][key] for r in done if key in r["stages_s"]]
        return round(float(np.percentile(values, 95)), 3) if values else None

    by_object: dict[str, list[bool]] = {}
    for r in results:
        target = r.get("request", {}).get("target", "?")
        by_object.setdefault(target.split("_", 1)[-1], []).append(bool(r["success"]))
    outcomes: dict[str, int] = {}
    for r in results:
        if not r["success"]:
            outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    handed = [r for r in done if r["success"]]
    first_try = [r["success"] and r.get("attempts", 1) == 1 for r in results]
    return {
        "success_rate": round(float(np.mean([r["success"] for r in results])), 4) if results else None,
        "first_try_success_rate": round(float(np.mean(first_try)), 4) if results else None,
        "retried": sum(r.get("attempts", 1) > 1 for r in results),
        "episodes": len(results),
        "latency_s": {"perception_planning_median": median("perception_planning_s"),
                      "perception_planning_p95": p95("perception_planning_s"),
                      "selection_median": median("selection_s"), "grasp_prediction_median": median("grasp_prediction_s"),
                      "pick_median": round(float(np.median([r["stages_s"]["pick_s"] for r in handed])), 2)
                      if handed else None,
                      "handover_median": round(float(np.median([r["stages_s"]["handover_s"] for r in handed])), 2)
                      if handed else None},
        "selection_accuracy": round(float(np.mean([r.get("selected_correct", False) for r in results])), 4)
        if results else None,
        "by_object": {k: f"{sum(v)}/{len(v)}" for k, v in sorted(by_object.items())},
        "failures": dict(sorted(outcomes.items(), key=lambda kv: -kv[1])),
        "paper_table_7_s": PAPER_TABLE_7_S,
    }


def e2e_markdown(report: dict) -> str:
    lat = report["latency_s"]
    p = PAPER_TABLE_7_S

    def s(v):
        return "n/a" if v is None else f"{v:.2f} s"
    lines = ["# End-to-end handover (Algorithm 3), simulated", "",
             f"{report['episodes']} episodes; success = the requested object ends in the person's hand, their part "
             "left free, no contact with table or person, limits held.", "",
             f"**Success rate: {100 * (report['success_rate'] or 0):.1f}%** (selection correct in "
             f"{100 * (report['selection_accuracy'] or 0):.1f}%); handed over on the first try "
             f"{100 * (report.get('first_try_success_rate') or 0):.1f}%, {report.get('retried', 0)} episodes "
             "looked again after a failed grasp", "",
             "## Timing (paper, Table 7)", "", "| stage | ours (median) | paper |", "|---|---|---|",
             f"| object selection (with part) | {s(lat['selection_median'])} | {p['selection']:.0f} s "
             f"({p['selection_with_part']:.0f} s) |",
             f"| robot grasp prediction (with hands) | {s(lat['grasp_prediction_median'])} | "
             f"{p['grasp_prediction']:.0f} s ({p['grasp_prediction_with_hands']:.0f} s) |",
             f"| perception + planning per request (p95) | {s(lat['perception_planning_median'])} "
             f"({s(lat['perception_planning_p95'])}) | 21-39 s |",
             f"| arm picks up the object (simulated time) | {s(lat['pick_median'])} | {p['pick']:.0f} s |",
             f"| handover to the person (simulated time) | {s(lat['handover_median'])} | {p['handover']:.0f} s |",
             "", "## By object", "", "| object | handed over |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in report["by_object"].items()]
    if report["failures"]:
        lines += ["", "## Failures", ""] + [f"- {count} x {outcome}" for outcome, count in report["failures"].items()]
    return "\n".join(lines) + "\n"


def save_e2e_figures(out: Path, report: dict, results: list[dict]) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(report["by_object"])
    rates = [int(v.split("/")[0]) / int(v.split("/")[1]) for v in report["by_object"].values()]
    fig, ax = plt.subplots(figsize=(9, 3.5))
    ax.bar(names, [100 * r for r in rates], color="#4a7")
    ax.set_ylabel("handed over (%)")
    ax.set_ylim(0, 100)
    ax.tick_params(axis="x", rotation=60)
    ax.set_title("End-to-end success by object")
    fig.tight_layout()
    fig.savefig(out / "e2e_success_by_object.png", dpi=110)
    plt.close(fig)
    stages = ("selection_s", "grasp_prediction_s")
    done = [r for r in results if r.get("stages_s")]
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.boxplot([[r["stages_s"][k] for r in done] for k in stages], tick_labels=["selection", "grasp planning"])
    ax.set_ylabel("wall time per request (s)")
    ax.set_title("Perception and planning latency")
    fig.tight_layout()
    fig.savefig(out / "e2e_latency.png", dpi=110)
    plt.close(fig)


def run_e2e_protocol(out_dir, scenes: int = 50, requests: int = 2, workers: int = 1, progress: bool = True,
                     seed: int = 0, scenario: str | None = None,
                     monitor_dir: str | None = None) -> tuple[dict, list[dict]]:
    """The episodes, resumable from ``out_dir/e2e.trials.jsonl``; `monitor_dir`: each episode run here keeps
    its monitor page there (the wrist camera drawn at 10 Hz: slower)."""
    import functools

    from handover_drake.evaluation.trials import run_trials

    specs = episode_specs(scenes, requests, seed, scenario)
    run = run_e2e_episode if monitor_dir is None else functools.partial(run_e2e_episode, monitor_dir=str(monitor_dir))
    results = run_trials(specs, run, Path(out_dir) / "e2e.trials.jsonl", workers, progress, "e2e")
    return summarise(results), results
