"""Command-line interface: `python -m handover_drake <verb>` or `handover-drake <verb>`.

Verbs
  simulate  run the station (robot holding its observation pose over the table),
            optionally live in Meshcat and recorded to a static HTML replay
  render    save the wrist camera's colour, depth and label images as PNGs
  scene     print the objects of a (seeded) scene as JSON
  bench     print performance figures (`bench station`: realtime factor, render time)

Every verb takes --scenario FILE (default: the shipped scenario) and --seed N,
which replaces the scenario's objects with the seeded randomizer's scene.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from handover_drake.models.catalog import CatalogError
from handover_drake.scenario import Scenario, ScenarioError, load_scenario, with_overrides


def _scenario(args) -> Scenario:
    scenario = load_scenario(args.scenario)
    return with_overrides(scenario, seed=args.seed, count=args.count)


def _add_scenario_flags(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", metavar="FILE", help="scenario YAML (default: the shipped default.yaml)")
    parser.add_argument("--seed", type=int, help="scene randomizer seed (replaces the scenario's objects)")
    parser.add_argument("--count", type=int, help="number of objects for the randomizer (8-10 in the paper)")


def _run_simulation(diagram, duration_s: float, realtime_rate: float, progress: bool,
                    meshcat=None, record: Path | None = None):
    from pydrake.systems.analysis import Simulator
    from tqdm import tqdm

    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    if meshcat is not None and record is not None:
        meshcat.StartRecording(set_visualizations_while_recording=True)
    simulator.Initialize()
    start = time.perf_counter()
    steps = max(1, int(round(duration_s / 0.1)))
    for k in tqdm(range(1, steps + 1), desc="simulating", unit="x0.1s", disable=not progress, leave=False):
        simulator.AdvanceTo(duration_s * k / steps)
    wall = time.perf_counter() - start
    if meshcat is not None and record is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record.parent.mkdir(parents=True, exist_ok=True)
        record.write_text(meshcat.StaticHtml())
    return simulator, wall


def cmd_simulate(args) -> int:
    from pydrake.geometry import StartMeshcat

    from handover_drake.station import build_holding_diagram

    scenario = _scenario(args)
    meshcat = StartMeshcat() if (args.meshcat or args.record) else None
    diagram, station = build_holding_diagram(scenario, meshcat)
    print(f"station: UR5e + gripper, {len(station.objects)} objects: "
          + ", ".join(f"{o.colour} {o.class_name}" for o in station.objects))
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}")
    rate = args.realtime_rate if args.realtime_rate is not None else (1.0 if args.meshcat else 0.0)
    record = Path(args.record) if args.record else None
    simulator, wall = _run_simulation(diagram, args.duration, rate, not args.quiet, meshcat, record)
    print(f"simulated {args.duration:.2f} s in {wall:.2f} s wall (realtime factor {args.duration / wall:.2f})")
    if record is not None:
        print(f"replay: {record}")
    if meshcat is not None and args.meshcat and (args.wait or (args.wait is None and sys.stdin.isatty())):
        print("Meshcat stays up; press Ctrl+C to quit.")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


def cmd_render(args) -> int:
    from pydrake.systems.analysis import Simulator

    from handover_drake.images import depth_array, label_array, label_colours, rgb_array, save_depth, save_rgb
    from handover_drake.station import build_holding_diagram

    scenario = _scenario(args)
    diagram, station = build_holding_diagram(scenario)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(args.settle)
    context = simulator.get_context()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rgb = rgb_array(diagram.GetOutputPort("camera.rgb_image").Eval(context))
    depth = depth_array(diagram.GetOutputPort("camera.depth_image").Eval(context))
    labels = label_array(diagram.GetOutputPort("camera.label_image").Eval(context))
    save_rgb(out / "rgb.png", rgb)
    save_depth(out / "depth_mm.png", out / "depth_preview.png", depth)
    save_rgb(out / "label.png", label_colours(labels))
    X_WC = diagram.GetOutputPort("camera.X_WC").Eval(context)
    meta = {"labels": {str(k): v for k, v in station.label_names.items()},
            "X_WC": X_WC.GetAsMatrix4().round(6).tolist(),
            "intrinsics": {"width": scenario.camera.width, "height": scenario.camera.height,
                           "fx": scenario.camera.fx, "fy": scenario.camera.fy,
                           "cx": (scenario.camera.width - 1) / 2, "cy": (scenario.camera.height - 1) / 2}}
    (out / "camera.json").write_text(json.dumps(meta, indent=2))
    print(f"wrote {out}/rgb.png, depth_mm.png (16-bit, mm), depth_preview.png, label.png, camera.json")
    return 0


def scene_description(scenario: Scenario) -> dict:
    """The scene as plain data: each object's class, colour, scale, parts and pose in W."""
    from pydrake.math import RollPitchYaw

    from handover_drake.models.catalog import load_catalog
    from handover_drake.scenes import resolve_objects
    from handover_drake.station import object_pose, table_pose

    catalog = load_catalog()
    X_WT = table_pose(scenario)
    objects = []
    for k, placement in enumerate(resolve_objects(scenario, catalog)):
        cls = catalog.get(placement.class_name)
        X_WO = object_pose(X_WT, placement)
        objects.append({
            "name": f"obj{k}_{cls.name}", "class": cls.name, "colour": placement.colour,
            "scale": placement.scale, "parts": list(cls.parts), "standard_part": cls.standard_part,
            "mass_kg": round(cls.mass_at(placement.scale), 4),
            "xyz": np.round(X_WO.translation(), 5).tolist(),
            "rpy_deg": np.round(np.degrees(RollPitchYaw(X_WO.rotation()).vector()), 3).tolist()})
    return {"seed": scenario.scene.seed if not scenario.objects else None,
            "table": {"center_xyz": scenario.table.center_xyz, "size_m": scenario.table.size_m},
            "objects": objects}


def cmd_scene(args) -> int:
    print(json.dumps(scene_description(_scenario(args)), indent=2))
    return 0


def bench_station(scenario: Scenario, duration_s: float = 5.0, camera_hz: float = 10.0) -> dict:
    """Realtime factor of a simulation with the camera rendering at `camera_hz`."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from handover_drake.station import build_holding_diagram
    from handover_drake.systems.frame_sampler import FrameSampler

    build_start = time.perf_counter()
    builder = DiagramBuilder()
    holding, station = build_holding_diagram(scenario)
    builder.AddSystem(holding)
    sampler = builder.AddSystem(FrameSampler(1.0 / camera_hz))
    # A real RGB-D camera delivers colour and depth; the label image is ground
    # truth rendered on demand for evaluation, so it is not part of the frame rate.
    for name in ("rgb_image", "depth_image"):
        builder.Connect(holding.GetOutputPort(f"camera.{name}"), sampler.GetInputPort(name))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.Initialize()
    build_s = time.perf_counter() - build_start
    start = time.perf_counter()
    simulator.AdvanceTo(duration_s)
    wall = time.perf_counter() - start
    renders = sampler.render_times_s
    return {"objects": len(station.objects), "sim_time_s": duration_s, "wall_time_s": round(wall, 3),
            "realtime_factor": round(duration_s / wall, 3), "build_s": round(build_s, 3),
            "frames": len(renders), "camera_hz": camera_hz,
            "render_ms_median": round(1000 * statistics.median(renders), 2) if renders else None,
            "render_ms_first": round(1000 * renders[0], 2) if renders else None}


def cmd_bench(args) -> int:
    scenario = _scenario(args)
    if args.target == "station":
        result = bench_station(scenario, args.duration, args.camera_hz)
        print(f"station bench ({result['objects']} objects, {result['sim_time_s']} s simulated, "
              f"camera at {result['camera_hz']} Hz: colour + depth)")
        print(f"  realtime factor     {result['realtime_factor']:.2f}   (goal >= 1)")
        print(f"  wall time           {result['wall_time_s']:.2f} s")
        print(f"  render per frame    {result['render_ms_median']:.1f} ms median "
              f"({result['frames']} frames; first {result['render_ms_first']:.1f} ms)")
        print(f"  build               {result['build_s']:.2f} s")
        if args.json:
            print(json.dumps(result))
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="handover-drake", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    sim = verbs.add_parser("simulate", help="run the station; watch it in Meshcat",
                           description="Simulate the station: the UR5e holds its observation pose over the "
                                       "table of objects. With --meshcat, watch it live (the URL is printed); "
                                       "with --record FILE, save Meshcat's static HTML replay.")
    _add_scenario_flags(sim)
    sim.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    sim.add_argument("--meshcat", action="store_true", help="start Meshcat and show the simulation live")
    sim.add_argument("--record", metavar="OUT.html", help="save a static HTML replay (implies Meshcat)")
    sim.add_argument("--realtime-rate", type=float, help="target realtime rate (default 1 with --meshcat, "
                                                          "else as fast as possible)")
    sim.add_argument("--wait", action=argparse.BooleanOptionalAction, default=None,
                     help="keep Meshcat up after the run until Ctrl+C (default: when run from a terminal)")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=cmd_simulate)

    render = verbs.add_parser("render", help="save the wrist camera's images as PNGs",
                              description="Render the wrist camera from the observation pose and save rgb.png, "
                                          "depth_mm.png (16-bit millimetres), depth_preview.png, label.png "
                                          "(ground truth, one colour per object part) and camera.json "
                                          "(intrinsics, X_WC, label names).")
    _add_scenario_flags(render)
    render.add_argument("--out", default="out/render", help="output folder (default out/render)")
    render.add_argument("--settle", type=float, default=0.0, help="simulate this long before rendering (s)")
    render.set_defaults(func=cmd_render)

    scene = verbs.add_parser("scene", help="print a scene's objects as JSON",
                             description="Print the objects of the scenario's scene (or the seeded "
                                         "randomizer's): class, colour, scale, parts, mass and pose in W.")
    _add_scenario_flags(scene)
    scene.set_defaults(func=cmd_scene)

    bench = verbs.add_parser("bench", help="print performance figures",
                             description="Benchmarks. `station`: realtime factor of a simulation with the "
                                         "wrist camera rendering colour and depth at 10 Hz, and the "
                                         "median render time per frame.")
    bench.add_argument("target", choices=["station"], help="what to measure")
    _add_scenario_flags(bench)
    bench.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    bench.add_argument("--camera-hz", type=float, default=10.0, help="camera frame rate (default 10)")
    bench.add_argument("--json", action="store_true", help="also print the figures as one JSON line")
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, CatalogError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
