"""`sweep`: scenario overrides times protocols and seeds; one folder per point, a table and plots."""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path


def add(verbs) -> None:
    """The `sweep` verb's flags."""
    sweep = verbs.add_parser("sweep", help="a grid or list of scenario overrides x protocols x seeds",
                             description="Run evaluate's protocols at every point of a sweep file (a grid or a "
                                         "list of scenario overrides such as gaze.sigma_px: [40, 57, 80]; see "
                                         "evaluation/sweep.py) and seed: OUT/<point>/seed<k>/ holds each run "
                                         "(resumable, as evaluate), OUT/sweep.csv and OUT/sweep.md every "
                                         "figure, OUT/sweep_<figure>.png each figure against each swept setting.")
    sweep.add_argument("file", help="the sweep YAML")
    sweep.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    sweep.add_argument("--workers", type=int, default=1, help="parallel processes, or Ray CPUs (as evaluate)")
    sweep.add_argument("--engine", choices=("processes", "ray"), default="processes", help="as evaluate's")
    sweep.add_argument("--address", help="the Ray cluster to join (as evaluate's)")
    sweep.add_argument("--quiet", action="store_true", help="no progress bars")
    sweep.set_defaults(func=run)


def run(args) -> int:
    import contextlib
    import io

    from handover_drake.cli.evaluate import PROTOCOLS
    from handover_drake.cli.evaluate import add as add_evaluate
    from handover_drake.evaluation.sweep import (
        apply_overrides,
        headline,
        load_sweep,
        point_name,
    )
    from handover_drake.scenario import dump_scenario, load_scenario

    plan = load_sweep(args.file, list(PROTOCOLS))
    evaluate_parser = argparse.ArgumentParser(prog="handover-drake")   # evaluate's own flags, as its verb has them
    add_evaluate(evaluate_parser.add_subparsers(dest="verb", required=True))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    base = load_scenario(plan.scenario)
    rows = []
    total = len(plan.points) * len(plan.seeds) * len(plan.protocols)
    done = 0
    for point in plan.points:
        folder = out / point_name(point)
        folder.mkdir(parents=True, exist_ok=True)
        scenario_file = folder / "scenario.yaml"
        scenario_file.write_text(dump_scenario(apply_overrides(base, point)))
        for seed in plan.seeds:
            for protocol in plan.protocols:
                done += 1
                run_dir = folder / f"seed{seed}"
                argv = ["evaluate", "--protocol", protocol, "--scenario", str(scenario_file), "--seed", str(seed),
                        "--out", str(run_dir), "--workers", str(args.workers), "--engine", args.engine]
                argv += ["--address", args.address] if args.address else []
                argv += ["--quiet"] if args.quiet else []
                for key, value in plan.options.items():
                    argv += [f"--{key.replace('_', '-')}", str(value)]
                print(f"[{done}/{total}] {point_name(point)} seed {seed}: {protocol}", flush=True)
                evaluate_args = evaluate_parser.parse_args(argv)
                with contextlib.redirect_stdout(io.StringIO()):
                    code = evaluate_args.func(evaluate_args)
                if code != 0:
                    print(f"error: {protocol} at {point_name(point)} seed {seed} exited {code}", file=sys.stderr)
                    return code
                report = json.loads((run_dir / f"{protocol}.json").read_text())
                for figure, value in headline(report).items():
                    rows.append({**{k: point.get(k) for k in plan.settings}, "seed": seed, "protocol": protocol,
                                 "figure": figure, "value": value})
    write_tables(out, plan.settings, rows)
    print(f"wrote {out / 'sweep.md'}, {out / 'sweep.csv'} and {len(plot_figures(out, plan.settings, rows))} plots")
    return 0


def write_tables(out: Path, settings: list[str], rows: list[dict]) -> None:
    fields = [*settings, "seed", "protocol", "figure", "value"]
    with open(out / "sweep.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
    columns = list(dict.fromkeys(f"{r['protocol']}: {r['figure']}" for r in rows))
    keyed: dict[tuple, dict] = {}
    for r in rows:
        keyed.setdefault((*(r[s] for s in settings), r["seed"]), {})[f"{r['protocol']}: {r['figure']}"] = r["value"]
    lines = ["| " + " | ".join([*settings, "seed", *columns]) + " |", "|" + "---|" * (len(settings) + 1 + len(columns))]
    for key, values in keyed.items():
        cells = [str(k) for k in key] + [f"{values[c]:.4g}" if c in values else "" for c in columns]
        lines.append("| " + " | ".join(cells) + " |")
    (out / "sweep.md").write_text("# Sweep\n\n" + "\n".join(lines) + "\n")


def plot_figures(out: Path, settings: list[str], rows: list[dict]) -> list[Path]:
    """One plot per figure: its mean over seeds (and the other settings) against each numeric setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    numeric = [s for s in settings if all(isinstance(r[s], (int, float)) and not isinstance(r[s], bool)
                                          for r in rows if r[s] is not None)]
    paths = []
    for figure in dict.fromkeys(f"{r['protocol']}: {r['figure']}" for r in rows):
        chosen = [r for r in rows if f"{r['protocol']}: {r['figure']}" == figure]
        if not numeric or len({tuple(r[s] for s in settings) for r in chosen}) < 2:
            continue
        fig, axes = plt.subplots(1, len(numeric), figsize=(4 * len(numeric), 3), squeeze=False)
        for ax, setting in zip(axes[0], numeric):
            xs = sorted({r[setting] for r in chosen if r[setting] is not None})
            ax.plot(xs, [np.mean([r["value"] for r in chosen if r[setting] == x]) for x in xs], "o-")
            ax.set_xlabel(setting)
            ax.set_ylabel(figure)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / ("sweep_" + "".join(c if c.isalnum() else "_" for c in figure) + ".png")
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths
