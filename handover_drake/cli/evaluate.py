"""`evaluate`: the paper's experiments in simulation, one protocol or all (`PROTOCOLS`, in order)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from handover_drake.scenario import Scenario, load_scenario


@dataclass(frozen=True)
class Protocol:
    """One experiment: `run(args, scenario, out)` writes DIR/<name>.json and .md and returns the markdown."""

    run: Callable[[argparse.Namespace, Scenario, Path], str]
    help: str
    trials: int | None = None          # --trials' default for it (None: it takes no --trials)
    in_all: bool = True                # run by `--protocol all`


def _gaze(args, scenario: Scenario, out: Path) -> str:
    from handover_drake.evaluation import gaze_protocol as gp
    report, example = gp.run_gaze_protocol(scenario, scenes=args.scenes, seed=args.seed, noise_deg=args.noise_deg,
                                           progress=not args.quiet, out_dir=out, workers=args.workers)
    gp.write_outputs(out, "gaze", report, gp.gaze_markdown(report))
    if example is not None:
        gp.save_gaze_figure(out / "gaze_heatmap.png", scenario, example)
    return gp.gaze_markdown(report)


def _gaze_margin(args, scenario: Scenario, out: Path) -> str:
    from handover_drake.evaluation import gaze_protocol as gp
    results = gp.run_margin_protocol(scenario, seed=args.seed, trials_per_gap=args.trials, noise_deg=args.noise_deg,
                                     progress=not args.quiet, out_dir=out, workers=args.workers)
    gp.write_outputs(out, "gaze-margin", results, gp.margin_markdown(results))
    return gp.margin_markdown(results)


def _selection(args, scenario: Scenario, out: Path) -> str:
    from handover_drake.evaluation import gaze_protocol as gp
    from handover_drake.evaluation import selection_protocol as sp
    report = sp.run_selection_protocol(scenario, scenes=args.scenes, seed=args.seed, noise_deg=args.noise_deg,
                                       progress=not args.quiet, out_dir=out, workers=args.workers)
    gp.write_outputs(out, "selection", report, sp.selection_markdown(report))
    return sp.selection_markdown(report)


def _grasp_preference(args, scenario: Scenario, out: Path) -> str:
    from handover_drake.evaluation import gaze_protocol as gp
    from handover_drake.evaluation import grasp_protocol as gr
    report = gr.run_grasp_protocol(scenario, scenes=args.scenes, seed=args.seed, progress=not args.quiet, out_dir=out,
                                   workers=args.workers)
    gp.write_outputs(out, "grasp-preference", report, gr.grasp_markdown(report))
    return gr.grasp_markdown(report)


def _stability(args, scenario: Scenario, out: Path) -> str:
    from handover_drake.evaluation import gaze_protocol as gp
    from handover_drake.evaluation import stability_protocol as st
    classes = args.classes.split(",") if args.classes else st.TABLE_6_CLASSES
    report = st.run_stability_protocol(out, trials=args.trials, classes=classes, workers=args.workers,
                                       progress=not args.quiet, seed=args.seed, scenario=args.scenario)
    gp.write_outputs(out, "stability", report, st.stability_markdown(report))
    return st.stability_markdown(report)


def _e2e(args, scenario: Scenario, out: Path) -> str:
    from handover_drake.evaluation import e2e_protocol as e2e
    from handover_drake.evaluation import gaze_protocol as gp
    report, results = e2e.run_e2e_protocol(out, scenes=args.scenes, requests=args.requests, workers=args.workers,
                                           progress=not args.quiet, seed=args.seed, scenario=args.scenario,
                                           monitor_dir=args.monitor_record)
    gp.write_outputs(out, "e2e", report, e2e.e2e_markdown(report))
    e2e.save_e2e_figures(out, report, results)
    return e2e.e2e_markdown(report)


def _novel_objects(args, scenario: Scenario, out: Path) -> str:
    from handover_drake.evaluation import gaze_protocol as gp
    from handover_drake.evaluation import novel_protocol as novel
    from handover_drake.models.catalog import CatalogError

    if not args.catalog:
        raise CatalogError("--protocol novel-objects needs --catalog FILE (a catalog of your own objects; see "
                           "`handover-drake catalog check`)")
    report, _ = novel.run_novel_protocol(out, args.catalog, knows=args.robot_knows, scenes=args.scenes,
                                         workers=args.workers, progress=not args.quiet, seed=args.seed,
                                         scenario=args.scenario)
    gp.write_outputs(out, "novel-objects", report, novel.novel_markdown(report))
    return novel.novel_markdown(report)


PROTOCOLS: dict[str, Protocol] = {
    "gaze": Protocol(_gaze, "Table 1 (50 scenes x 2 targets x 3 participants)"),
    "gaze-margin": Protocol(_gaze_margin, "the smallest gap between two identical objects that gaze still tells "
                                          "apart, small/medium/large", trials=10),
    "selection": Protocol(_selection, "Tables 3-4 (language only, gaze only, both; z-tests) and the detector's "
                                      "precision, recall and mask IoU"),
    "grasp-preference": Protocol(_grasp_preference, "Table 5 (robot part, human part, none)"),
    "stability": Protocol(_stability, "Table 6 in physics (lift and hold)", trials=3),
    "e2e": Protocol(_e2e, "whole handovers, 50 scenes x 2 requests, success and Table 7 timing, plots"),
    "novel-objects": Protocol(_novel_objects, "whole handovers of a user catalog's objects (--catalog FILE) among "
                                              "shipped ones, one an episode (--scenes of them; not in all)",
                              in_all=False),
}


def add(verbs) -> None:
    """The `evaluate` verb's flags."""
    described = " ".join(f"{name}: {p.help}." for name, p in PROTOCOLS.items())
    evaluate = verbs.add_parser("evaluate", help="the paper's experiments in simulation",
                                description="Run one of the paper's experiments in simulation and write "
                                            f"DIR/<protocol>.json and DIR/<protocol>.md (and figures). {described} "
                                            "all: every protocol and DIR/report.md. stability and e2e log each "
                                            "trial to DIR/<protocol>.trials.jsonl: an interrupted run resumes "
                                            "where it stopped.")
    evaluate.add_argument("--protocol", required=True, choices=[*PROTOCOLS, "all"])
    evaluate.add_argument("--scenario", metavar="FILE", help="scenario YAML (default: the shipped one)")
    evaluate.add_argument("--seed", type=int, default=0, help="base seed of the scenes and participants")
    evaluate.add_argument("--scenes", type=int, default=50,
                          help="number of scenes (gaze, selection, grasp-preference, e2e, novel-objects; default 50)")
    evaluate.add_argument("--trials", type=int,
                          help="trials per gap and participant (gaze-margin, default 10); per object and setting "
                               "(stability, default 3)")
    evaluate.add_argument("--classes", help="comma-separated object classes (stability; default: Table 6's 15)")
    evaluate.add_argument("--workers", type=int, default=1,
                          help="parallel processes (gaze, gaze-margin, selection, grasp-preference, stability, e2e, "
                               "novel-objects)")
    evaluate.add_argument("--engine", choices=("processes", "ray"), default="processes",
                          help="processes (--workers on this machine) or ray: every gaze, selection and "
                               "grasp-preference scene, every gaze-margin participant and size, and every stability, "
                               "e2e and novel-objects trial a Ray task, on a local Ray or a cluster (--address); the "
                               "same records, resumable either way")
    evaluate.add_argument("--address", help="the Ray cluster to join (auto, ray://host:port; default: start a "
                                            "local Ray with --workers CPUs)")
    evaluate.add_argument("--requests", type=int, default=2, help="requests per scene (e2e; default 2)")
    evaluate.add_argument("--noise-deg", type=float, help="every participant's mean angular gaze error (deg)")
    evaluate.add_argument("--catalog", metavar="FILE", help="a catalog of your own objects (novel-objects)")
    knows = evaluate.add_mutually_exclusive_group()
    knows.add_argument("--robot-knows", dest="robot_knows", action="store_true", default=None,
                       help="novel-objects: every catalog class known to the robot (default: as the file says)")
    knows.add_argument("--robot-does-not-know", dest="robot_knows", action="store_false",
                       help="novel-objects: no catalog class known to the robot: asked for as 'that one' or by name")
    evaluate.add_argument("--monitor-record", metavar="DIR",
                          help="e2e: keep each episode's monitor page in DIR/<scene>_<request> (replay with "
                               "`live --replay`; the wrist camera drawn at 10 Hz makes episodes slower)")
    evaluate.add_argument("--out", default="out/eval", help="output folder (default out/eval)")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(func=run)


def run(args) -> int:
    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    names = [n for n, p in PROTOCOLS.items() if p.in_all] if args.protocol == "all" else [args.protocol]
    from handover_drake.evaluation.trials import ProcessEngine, RayEngine, engine

    runner = None
    if args.engine == "ray":
        try:
            runner = RayEngine(args.address, num_cpus=max(args.workers, 1))
        except RuntimeError as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
    elif args.workers > 1:                    # one pool for every protocol of the run
        runner = ProcessEngine(args.workers)
    sections = []
    with engine(runner):
        for name in names:
            if len(names) > 1:
                print(f"== {name} ==")
            protocol = PROTOCOLS[name]
            trials = args.trials if args.trials is not None else protocol.trials
            markdown = protocol.run(argparse.Namespace(**{**vars(args), "trials": trials}), scenario, out)
            print(markdown)
            sections.append((out / f"{name}.md").read_text())
    if len(names) > 1:
        report = "# handover_drake: the paper's experiments in simulation\n\n" + "\n".join(sections)
        (out / "report.md").write_text(report)
        print(f"one report: {out / 'report.md'}")
    print(f"results in {out}/")
    return 0
