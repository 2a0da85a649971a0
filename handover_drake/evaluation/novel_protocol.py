"""Handovers of a user's own objects (issue 21): one class of a catalog file among shipped objects.

Each episode places one object of the catalog (its classes in turn) among `others` shipped objects,
a simulated participant looks at it and asks for it: by its name or a synonym in turn when the robot
knows the class ("Hand me the pill bottle, I want to hold the cap." when it has parts to choose between),
"Give me that one." or its name when it does not (with "I want to hold the handle." when it has parts). The whole Diagram runs and is judged as in e2e.
`robot_knows` is the catalog's, or forced for every class (`knows=True|False`: the protocol writes a copy
of the catalog with it, beside the trials). Episodes go to DIR/novel-objects.trials.jsonl as they finish
(resumable), `workers` processes at a time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

UNKNOWN_COMMANDS = ("Give me that one.", "Please give me the {name}.")
SCENE_SEED = 80000
MIN_OTHERS = 2             # shipped objects beside the catalog's, at the least


def catalog_copy(catalog: str | Path, out_dir: Path, knows: bool | None) -> str:
    """The catalog file to run: `catalog` itself, or a copy with every class's `robot_knows` set (mesh
    paths made absolute)."""
    catalog = Path(catalog).resolve()
    if knows is None:
        return str(catalog)
    data = yaml.safe_load(catalog.read_text())
    for spec in data["classes"].values():
        spec["mesh"] = str((catalog.parent / spec["mesh"]).resolve())
        spec["robot_knows"] = bool(knows)
    path = Path(out_dir) / f"novel-objects.catalog.{'known' if knows else 'unknown'}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path.resolve())


def episode_specs(catalog: str, classes: list[str], scenes: int, seed: int = 0, others: int = 5,
                  scenario: str | None = None) -> list[dict]:
    extra = {"scenario": str(scenario)} if scenario else {}
    return [{"catalog": catalog, "class": classes[s % len(classes)], "scene_seed": SCENE_SEED + 1009 * seed + s,
             "others": others, **extra} for s in range(scenes)]


def request_for(spec: dict, view, cls, knows: bool):
    """The episode's request: the catalog object in view, asked for as `knows` allows."""
    from handover_drake.diagram import HandoverRequest
    from handover_drake.evaluation.e2e_protocol import PARTICIPANT_NAMES

    target = next(o for o in view.objects if o.class_name == cls.name)
    k = spec["scene_seed"]
    words = [cls.name.replace("_", " "), *cls.synonyms]
    name = words[k % len(words)]
    parts = [p for p in cls.parts if p != "body"]
    holds_part = bool(parts) and cls.standard_part != "body"
    if not knows:
        # The person says which part they will hold, known object or not: the robot must leave it free.
        command = UNKNOWN_COMMANDS[k % len(UNKNOWN_COMMANDS)].format(name=name)
        if holds_part:
            command = command[:-1] + f", I want to hold the {cls.standard_part}."
    elif holds_part:
        command = f"Hand me the {name}, I want to hold the {cls.standard_part}."
    else:
        command = f"Please give me the {name}."
    participant = PARTICIPANT_NAMES[k % len(PARTICIPANT_NAMES)]
    return HandoverRequest(command, target.name, cls.standard_part, True, participant, k * 10)


def scenario_for(spec: dict):
    """The episode's scenario: the catalog object and `others` shipped ones, placed by the randomizer."""
    import dataclasses

    from handover_drake.models.catalog import load_catalog
    from handover_drake.scenario import SceneRandomizerConfig, load_scenario
    from handover_drake.scenes import SceneError, resolve_objects

    base = load_scenario(spec.get("scenario"))
    rng = np.random.default_rng(spec["scene_seed"])
    shipped = sorted(load_catalog().classes)
    others = [str(c) for c in rng.choice(shipped, size=spec["others"], replace=False)]
    # A large object (a cracker box lying flat) may leave no room for every other one: one fewer until it fits.
    for beside in range(len(others), MIN_OTHERS - 1, -1):
        scene = SceneRandomizerConfig(seed=spec["scene_seed"], count=1 + beside, classes=[spec["class"], *others[:beside]])
        scenario = dataclasses.replace(base, catalogs=[*base.catalogs, spec["catalog"]], scene=scene,
                                       objects=[]).validate()
        try:
            resolve_objects(scenario)
            return scenario
        except SceneError:
            if beside == MIN_OTHERS:
                raise


def run_novel_episode(spec: dict) -> dict:
    from handover_drake.evaluation.episode import run_recorded
    from handover_drake.person.scene_truth import render_view
    from handover_drake.scenario import catalog_of
    from handover_drake.station import build_station

    def prepare():
        scenario = scenario_for(spec)
        cls = catalog_of(scenario).get(spec["class"])
        station = build_station(scenario)
        view = render_view(scenario, station)
        return (scenario, request_for(spec, view, cls, cls.robot_knows), {"robot_knows": cls.robot_knows}, view,
                station)
    return run_recorded(spec, prepare)


def summarise(results: list[dict]) -> dict:
    def rate(values):
        return round(float(np.mean(values)), 4) if values else None

    per_class: dict[str, dict] = {}
    for r in results:
        entry = per_class.setdefault(r["spec"]["class"], {"episodes": 0, "handed_over": 0, "selected": 0})
        entry["episodes"] += 1
        entry["handed_over"] += bool(r["success"])
        entry["selected"] += bool(r.get("selected_correct"))
    constrained = [r["part_left_free"] for r in results if r.get("part_left_free") is not None]
    outcomes: dict[str, int] = {}
    for r in results:
        if not r["success"]:
            outcomes[r["outcome"]] = outcomes.get(r["outcome"], 0) + 1
    return {"success_rate": rate([bool(r["success"]) for r in results]),
            "selected_rate": rate([bool(r.get("selected_correct")) for r in results]),
            "part_left_free_rate": rate(constrained), "part_asked": len(constrained),
            "episodes": len(results), "per_class": per_class,
            "failures": dict(sorted(outcomes.items(), key=lambda kv: -kv[1]))}


def novel_markdown(report: dict) -> str:
    def pct(v):
        return "n/a" if v is None else f"{100 * v:.1f}%"
    lines = ["# Handovers of a user catalog's objects", "",
             f"{report['episodes']} episodes, one catalog object among shipped ones, asked for as the robot's "
             "knowledge allows.", "",
             f"**Handed over: {pct(report['success_rate'])}**; selected right {pct(report['selected_rate'])}; "
             f"the person's part left free {pct(report['part_left_free_rate'])} of {report['part_asked']}", "",
             "| class | episodes | handed over | selected right |", "|---|---|---|---|"]
    lines += [f"| {name} | {c['episodes']} | {c['handed_over']} | {c['selected']} |"
              for name, c in sorted(report["per_class"].items())]
    if report["failures"]:
        lines += ["", "## Failures", ""] + [f"- {n} x {o}" for o, n in report["failures"].items()]
    return "\n".join(lines) + "\n"


def run_novel_protocol(out_dir, catalog: str, knows: bool | None = None, scenes: int = 20, workers: int = 1,
                       progress: bool = True, seed: int = 0, scenario: str | None = None) -> tuple[dict, list]:
    from handover_drake.evaluation.trials import run_trials
    from handover_drake.models.catalog import load_catalog
    from handover_drake.models.user_catalog import read_catalog_file

    out_dir = Path(out_dir)
    path = catalog_copy(catalog, out_dir, knows)
    shipped = load_catalog()
    classes = [r.name for r in read_catalog_file(path, shipped.named_colours, set(shipped.classes))[1]]
    specs = episode_specs(path, classes, scenes, seed, scenario=scenario)
    results = run_trials(specs, run_novel_episode, out_dir / "novel-objects.trials.jsonl", workers, progress,
                         "novel objects")
    report = summarise(results)
    report["catalog"], report["robot_knows"] = str(Path(catalog).resolve()), knows
    return report, results
