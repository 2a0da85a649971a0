"""Command-line interface: `python -m handover_drake <verb>` or `handover-drake <verb>`.

Verbs
  simulate  run the station (robot holding its observation pose over the table),
            optionally live in Meshcat and recorded to a static HTML replay
  render    save the wrist camera's colour, depth and label images as PNGs
  scene     print the objects of a (seeded) scene as JSON
  parse     parse a spoken command into {"object", "part", "holder"} (JSON)
  live      a handover driven by a real person: a webcam (or a face video) and their words
  calibrate fit a person's gaze calibration by looking at targets on the monitor page
  gaze      gaze from a face video or camera: a track on the monitor and a heatmap overlay
  evaluate  run one of the paper's experiments in simulation (`--protocol gaze`, `gaze-margin`,
            `selection`, `grasp-preference`, `stability`, `e2e`, or `all`)
  sweep     a grid or list of scenario overrides x protocols x seeds: a table and plots
  bench     print performance figures (`bench station`, `gaze`, `language`, `selection`, `grasp`,
            `control`, or `all`)
  catalog   check a user catalog file (your own objects as meshes: `catalog check FILE`) or render
            its classes and parts (`catalog show FILE --out DIR`)

One module per verb in this package (`add(verbs)` its flags, `run(args)` the verb), listed in
`VERBS`; the protocols are `evaluate.PROTOCOLS`, the benchmarks `bench.TARGETS`.

Every verb takes --scenario FILE (default: the shipped scenario) and --seed N,
which replaces the scenario's objects with the seeded randomizer's scene.
"""

from __future__ import annotations

import argparse
import sys

from handover_drake.cli import (
    bench,
    calibrate,
    catalog,
    evaluate,
    gaze,
    live,
    parse,
    render,
    scene,
    simulate,
    sweep,
)
from handover_drake.models.catalog import CatalogError
from handover_drake.scenario import ScenarioError

VERBS = (simulate, live, calibrate, render, scene, parse, gaze, evaluate, sweep, bench, catalog)   # each module: add(verbs) and run(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="handover-drake", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    for verb in VERBS:
        verb.add(verbs)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, CatalogError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
