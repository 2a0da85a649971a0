"""Command-line interface: `python -m handover_drake <verb>` or `handover-drake <verb>`.

Verbs
  simulate  run the station (robot holding its observation pose over the table),
            optionally live in Meshcat and recorded to a static HTML replay
  render    save the wrist camera's colour, depth and label images as PNGs
  scene     print the objects of a (seeded) scene as JSON
  parse     parse a spoken command into {"object", "part", "holder"} (JSON)
  gaze      gaze from a face video or camera: a track on the monitor and a heatmap overlay
  evaluate  run one of the paper's experiments in simulation (`--protocol gaze`, `gaze-margin`,
            `selection`, `grasp-preference`, `stability`)
  bench     print performance figures (`bench station`, `gaze`, `language`, `selection`, `grasp`,
            `control`)

Every verb takes --scenario FILE (default: the shipped scenario) and --seed N,
which replaces the scenario's objects with the seeded randomizer's scene.
"""

from __future__ import annotations

import argparse
import json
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
    bar = tqdm(range(1, steps + 1), desc=f"simulating {duration_s:g} s", unit="step", disable=not progress,
               leave=False)
    for k in bar:
        simulator.AdvanceTo(duration_s * k / steps)
    wall = time.perf_counter() - start
    if meshcat is not None and record is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record.parent.mkdir(parents=True, exist_ok=True)
        record.write_text(meshcat.StaticHtml())
    return simulator, wall


def _keep_meshcat_up(meshcat, args) -> None:
    if meshcat is not None and args.meshcat and (args.wait or (args.wait is None and sys.stdin.isatty())):
        print("Meshcat stays up; press Ctrl+C to quit.")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass


def cmd_simulate(args) -> int:
    from pydrake.geometry import StartMeshcat

    scenario = _scenario(args)
    meshcat = StartMeshcat() if (args.meshcat or args.record) else None
    if args.hold:
        from handover_drake.station import build_holding_diagram

        diagram, station = build_holding_diagram(scenario, meshcat)
        print(f"station: UR5e + gripper, {len(station.objects)} objects: "
              + ", ".join(f"{o.colour} {o.class_name}" for o in station.objects))
        if meshcat is not None:
            print(f"Meshcat: {meshcat.web_url()}")
        rate = args.realtime_rate if args.realtime_rate is not None else (1.0 if args.meshcat else 0.0)
        record = Path(args.record) if args.record else None
        _, wall = _run_simulation(diagram, args.duration or 5.0, rate, not args.quiet, meshcat, record)
        print(f"simulated {args.duration or 5.0:.2f} s in {wall:.2f} s wall "
              f"(realtime factor {(args.duration or 5.0) / wall:.2f})")
        if record is not None:
            print(f"replay: {record}")
        _keep_meshcat_up(meshcat, args)
        return 0
    return _simulate_handover(args, scenario, meshcat)


def _simulate_handover(args, scenario: Scenario, meshcat) -> int:
    """The whole handover (the demo): stage by stage results and times, a replay and a summary picture."""
    from tqdm import tqdm

    from handover_drake.diagram import HandoverRequest, build_handover_diagram, default_request, request_for_target
    from handover_drake.episode import MAX_EPISODE_S, simulate_episode
    from handover_drake.evaluation.episode import EpisodeRecorder, judge
    from handover_drake.evaluation.summary_figure import save_summary
    from handover_drake.person.scene_truth import render_view

    start = time.perf_counter()
    view = render_view(scenario)
    request = default_request(scenario, view)
    if args.target:
        try:
            request = request_for_target(view, args.target)
        except ValueError as error:
            print(f"error: --target {error}", file=sys.stderr)
            return 2
    if args.command is not None:
        request = HandoverRequest(args.command, request.target, args.hold_part or request.hold_part)
    elif args.hold_part:
        request = HandoverRequest(request.command, request.target, args.hold_part)
    if args.unwilling:
        request = HandoverRequest(request.command, request.target, request.hold_part, willing=False)
    print(f'the person looks at {request.target} and says: "{request.command}"')
    handover = build_handover_diagram(scenario, request, meshcat)
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}")
    record = Path(args.record) if args.record else None
    if meshcat is not None and record is not None:
        meshcat.StartRecording(set_visualizations_while_recording=True)
    rate = args.realtime_rate if args.realtime_rate is not None else (1.0 if args.meshcat else 0.0)
    bar = tqdm(total=round(args.duration or MAX_EPISODE_S, 1), desc="handover", unit="sim s",
               disable=args.quiet, leave=False, bar_format="{l_bar}{bar}| {n:.1f}/{total:.0f} sim s {postfix}")
    phases: list[tuple[float, str]] = []

    def progress(t: float, phase: str) -> None:
        if not phases or phases[-1][1] != phase:
            phases.append((t, phase))
            bar.set_postfix_str(phase)
        bar.n = round(t, 1)
        bar.refresh()

    recorder = EpisodeRecorder(handover)
    simulator = simulate_episode(handover, rate, progress, args.duration or MAX_EPISODE_S, (recorder,))
    bar.close()
    context = simulator.get_context()
    result = judge(handover, context, time.perf_counter() - start, recorder)
    if meshcat is not None and record is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        record.parent.mkdir(parents=True, exist_ok=True)
        record.write_text(meshcat.StaticHtml())
    selection = handover.selector.GetOutputPort("selection").Eval(handover.selector.GetMyContextFromRoot(context))
    grasp = handover.planner.GetOutputPort("grasp").Eval(handover.planner.GetMyContextFromRoot(context))
    command = handover.parser.GetOutputPort("command").Eval(handover.parser.GetMyContextFromRoot(context))
    stages = result.stages_s
    print(f"  parse      object={command.object!r} part={command.part!r} holder={command.holder!r}")
    print(f"  select     {selection.object_label or '-'}: {selection.reason}  [{stages['selection_s']:.2f} s]")
    print(f"  grasp      {'ok' if grasp.ok else 'none'}: {grasp.reason}  [{stages['grasp_prediction_s']:.2f} s]")
    for (t0, phase), (t1, _) in zip(phases, phases[1:] + [(context.get_time(), "")]):
        print(f"  {phase:<10} {t0:5.1f} -> {t1:5.1f} s (sim)")
    for note in result.notes:                    # grasps blocked or missed, a second look
        print(f"  note       {note}")
    tries = f"; {result.attempts} tries" if result.attempts > 1 else ""
    print(f"  result     {result.outcome}  (pick {stages['pick_s']:.1f} s, handover {stages['handover_s']:.1f} s "
          f"simulated; {result.wall_s:.1f} s wall{tries})")
    out = Path(args.out)
    picture = save_summary(out / "summary.png", handover, context, result)
    (out / "result.json").write_text(json.dumps(result.as_dict(), indent=1, default=float))
    print(f"summary picture: {picture}; result: {out / 'result.json'}" + (f"; replay: {record}" if record else ""))
    _keep_meshcat_up(meshcat, args)
    return 0 if result.success else 1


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


def _bench_all(args, scenario: Scenario) -> int:
    """Every benchmark, then one whole handover: Table 7's stages on this machine."""
    from handover_drake.evaluation.episode import run_episode
    from handover_drake.evaluation.benchmarks import (
        bench_control,
        bench_gaze,
        bench_grasp,
        bench_language,
        bench_selection,
    )

    figures = {"language": bench_language(), "gaze": bench_gaze(scenario), "selection": bench_selection(scenario),
               "grasp": bench_grasp(scenario), "control": bench_control(scenario)}
    result, _, _ = run_episode(scenario)
    figures["handover"] = {"outcome": result.outcome, **result.stages_s, "wall_s": result.wall_s,
                           "sim_s": result.sim_s}
    g, sel, h = figures["grasp"], figures["selection"], figures["handover"]
    print("| stage (paper, Table 7) | this machine | paper |")
    print("|---|---|---|")
    print(f"| object selection (median / p95) | {sel['median_s']:.2f} / {sel['p95_s']:.2f} s | 4 s (7 s with part) |")
    print(f"| robot grasp prediction with hands (median / p95) | {g['none']['median_s']:.2f} / "
          f"{g['none']['p95_s']:.2f} s | 17 s (32 s with hands) |")
    print(f"| language parse (median) | {figures['language']['median_ms']:.1f} ms | - |")
    print(f"| gaze estimator per frame (median) | {figures['gaze']['estimator_ms_median']:.1f} ms | - |")
    print(f"| RMP controller step (median) | {figures['control']['median_ms']:.2f} ms | - |")
    print(f"| arm picks up the object (demo, simulated) | {h['pick_s']:.1f} s | 5 s |")
    print(f"| handover to the person (demo, simulated) | {h['handover_s']:.1f} s | 14 s |")
    print(f"| demo episode: perception + planning / wall | {h['perception_planning_s']:.2f} s / {h['wall_s']:.1f} s "
          f"| 55 s total |")
    print(f"demo outcome: {h['outcome']}")
    if args.json:
        print(json.dumps(figures, default=float))
    return 0


def cmd_scene(args) -> int:
    print(json.dumps(scene_description(_scenario(args)), indent=2))
    return 0


def cmd_bench(args) -> int:
    from handover_drake.evaluation.benchmarks import (
        bench_control,
        bench_gaze,
        bench_grasp,
        bench_language,
        bench_selection,
        bench_station,
    )

    scenario = _scenario(args)
    if args.target == "all":
        return _bench_all(args, scenario)
    if args.target == "grasp":
        result = bench_grasp(scenario)
        print("grasp bench (Algorithm 2 per request on 640x480 frames)")
        print(f"  with hand prediction (no part)  {result['none']['median_s'] * 1000:.0f} ms median, "
              f"{result['none']['p95_s'] * 1000:.0f} ms p95   (goal < 500 ms)")
        print(f"  with a stated part              {result['part']['median_s'] * 1000:.0f} ms median, "
              f"{result['part']['p95_s'] * 1000:.0f} ms p95")
        if args.json:
            print(json.dumps(result))
    if args.target == "control":
        result = bench_control(scenario)
        print(f"control bench (RmpController step: arm kinematics, RMP tree with {result['obstacles']} obstacle "
              f"spheres, inverse dynamics, payload observer; {result['steps']} steps)")
        print(f"  step time   {result['median_ms']:.3f} ms median, {result['p95_ms']:.3f} ms p95   (goal < 1 ms; "
              "runs at 500 Hz)")
        if args.json:
            print(json.dumps(result))
    if args.target == "selection":
        result = bench_selection(scenario)
        print(f"selection bench ({result['requests']} requests on 640x480 frames: segmentation, detection, "
              "gaze scoring, part)")
        print(f"  latency   {result['median_s'] * 1000:.0f} ms median, {result['p95_s'] * 1000:.0f} ms p95 "
              f"(segmentation {result['segmentation_median_s'] * 1000:.0f} ms)   (goal < 300 ms)")
        if args.json:
            print(json.dumps(result))
    if args.target == "language":
        result = bench_language()
        print(f"language bench ({result['commands']} commands x 3, spaCy backend)")
        print(f"  parse latency   {result['median_ms']:.2f} ms median, {result['p95_ms']:.2f} ms p95   (goal < 10 ms)")
        if args.json:
            print(json.dumps(result))
    if args.target == "gaze":
        result = bench_gaze(scenario)
        print(f"gaze bench ({result['frames']} frames of a {result['image']} face photo, "
              f"heatmap {result['heatmap_size']})")
        print(f"  estimator (MediaPipe + iris model)   {result['estimator_ms_median']:.1f} ms/frame median")
        print(f"  heatmap (Eq. 2-4 + Gaussian)          {result['heatmap_ms_median']:.2f} ms/frame median")
        if args.json:
            print(json.dumps(result))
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


def cmd_parse(args) -> int:
    from handover_drake.perception.language import SpacyCommandParser

    finder = None
    if args.qa_model:
        from handover_drake.perception.language import QuestionAnsweringObjectFinder
        finder = QuestionAnsweringObjectFinder(args.qa_model)
    text = " ".join(args.text)
    if args.wav:
        from handover_drake.perception.speech import transcribe
        text = transcribe(args.wav, args.speech_model)
    command = SpacyCommandParser(finder)(text)
    print(json.dumps(command.as_dict()))
    if command.object is None:
        print(f"no object: {command.reason}", file=sys.stderr)
        return 1
    return 0


def cmd_gaze(args) -> int:
    from handover_drake.gaze_tracking import make_estimator, make_smoother, overlay, track, video_frames, write_track
    from handover_drake.images import save_rgb

    scenario = _scenario(args)
    eye_backend = None
    if args.gaze_net:
        from handover_drake.perception.face_gaze import TorchGazeNetBackend
        eye_backend = TorchGazeNetBackend(args.gaze_net)
    source = args.video if args.video is not None else args.camera
    if args.scene_image:
        import cv2
        bgr = cv2.imread(args.scene_image)
        if bgr is None:
            raise ScenarioError(f"cannot read scene image {args.scene_image}")
        scene_rgb = cv2.resize(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), (scenario.camera.width, scenario.camera.height))
    else:
        from handover_drake.person.scene_truth import render_view
        scene_rgb = render_view(scenario).rgb
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    estimator, smoother = make_estimator(scenario, eye_backend), make_smoother(scenario)
    writer = None
    if args.overlay_video:
        import cv2
        writer = cv2.VideoWriter(str(out / "gaze_overlay.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), scenario.gaze.rate_hz,
                                 (scenario.camera.width, scenario.camera.height))

        def on_frame(k, state):
            frame = overlay(scene_rgb, smoother.heatmap(state), smoother.pixel(state))
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    else:
        on_frame = None
    try:
        rows, state = track(video_frames(source, args.max_frames), estimator, smoother, on_frame)
    except FileNotFoundError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    finally:
        if writer is not None:
            writer.release()
        estimator.close()
    write_track(out, rows)
    save_rgb(out / "gaze_overlay.png", overlay(scene_rgb, smoother.heatmap(state), smoother.pixel(state)))
    found = sum(r.face_found for r in rows)
    on_screen = sum(r.reason == "ok" for r in rows)
    print(f"{len(rows)} frames: face in {found}, gaze on the screen in {on_screen}; final pixel of interest "
          f"{tuple(round(float(x), 1) for x in smoother.pixel(state))}")
    print(f"wrote {out}/gaze_track.csv, gaze_track.json, gaze_overlay.png" + (", gaze_overlay.mp4" if writer else ""))
    return 0 if rows else 1


def cmd_evaluate(args) -> int:
    from handover_drake.evaluation import gaze_protocol as gp

    scenario = load_scenario(args.scenario)
    out = Path(args.out)
    if args.protocol == "gaze":
        report, example = gp.run_gaze_protocol(scenario, scenes=args.scenes, seed=args.seed or 0,
                                               noise_deg=args.noise_deg, progress=not args.quiet)
        gp.write_outputs(out, "gaze", report, gp.gaze_markdown(report))
        if example is not None:
            gp.save_gaze_figure(out / "gaze_heatmap.png", scenario, example)
        print(gp.gaze_markdown(report))
    elif args.protocol == "selection":
        from handover_drake.evaluation import selection_protocol as sp
        report = sp.run_selection_protocol(scenario, scenes=args.scenes, seed=args.seed or 0,
                                           noise_deg=args.noise_deg, progress=not args.quiet)
        gp.write_outputs(out, "selection", report, sp.selection_markdown(report))
        print(sp.selection_markdown(report))
    elif args.protocol == "grasp-preference":
        from handover_drake.evaluation import grasp_protocol as gr
        report = gr.run_grasp_protocol(scenario, scenes=args.scenes, seed=args.seed or 0, progress=not args.quiet)
        gp.write_outputs(out, "grasp-preference", report, gr.grasp_markdown(report))
        print(gr.grasp_markdown(report))
    elif args.protocol == "stability":
        from handover_drake.evaluation import stability_protocol as st
        classes = args.classes.split(",") if args.classes else st.TABLE_6_CLASSES
        report = st.run_stability_protocol(out, trials=args.trials if args.trials != 10 else 3, classes=classes,
                                           workers=args.workers, progress=not args.quiet, seed=args.seed or 0,
                                           scenario=args.scenario)
        gp.write_outputs(out, "stability", report, st.stability_markdown(report))
        print(st.stability_markdown(report))
    elif args.protocol == "e2e":
        from handover_drake.evaluation import e2e_protocol as e2e
        report, results = e2e.run_e2e_protocol(out, scenes=args.scenes, requests=args.requests, workers=args.workers,
                                               progress=not args.quiet, seed=args.seed or 0, scenario=args.scenario)
        gp.write_outputs(out, "e2e", report, e2e.e2e_markdown(report))
        e2e.save_e2e_figures(out, report, results)
        print(e2e.e2e_markdown(report))
    elif args.protocol == "all":
        return _evaluate_all(args, scenario, out)
    elif args.protocol == "gaze-margin":
        results = gp.run_margin_protocol(scenario, seed=args.seed or 0, trials_per_gap=args.trials,
                                         noise_deg=args.noise_deg, progress=not args.quiet)
        gp.write_outputs(out, "gaze-margin", results, gp.margin_markdown(results))
        print(gp.margin_markdown(results))
    print(f"results in {out}/")
    return 0


ALL_PROTOCOLS = ("gaze", "gaze-margin", "selection", "grasp-preference", "stability", "e2e")


def _evaluate_all(args, scenario: Scenario, out: Path) -> int:
    """Every protocol in turn (each resumable where it logs trials), then one report beside the paper."""
    sections = []
    for protocol in ALL_PROTOCOLS:
        print(f"== {protocol} ==")
        sub = argparse.Namespace(**{**vars(args), "protocol": protocol})
        cmd_evaluate(sub)
        sections.append((out / f"{protocol}.md").read_text())
    report = "# handover_drake: the paper's experiments in simulation\n\n" + "\n".join(sections)
    (out / "report.md").write_text(report)
    print(f"one report: {out / 'report.md'}")
    return 0


def _add_simulate(verbs) -> None:
    """The `simulate` verb's flags."""
    sim = verbs.add_parser("simulate", help="run a whole handover (the demo); watch it in Meshcat",
                           description="Simulate one handover: a simulated person looks at an object on the "
                                       "monitor and asks for it; the robot selects it, plans a grasp that leaves "
                                       "the person's part free, picks it and hands it over. Prints each stage's "
                                       "result and time; writes OUT/summary.png and OUT/result.json. With "
                                       "--meshcat, watch it live (the URL is printed); with --record FILE, save "
                                       "Meshcat's static HTML replay. --hold: only the station, the arm holding "
                                       "its observation pose.")
    _add_scenario_flags(sim)
    sim.add_argument("--command", help='what the person says (default: e.g. "Hand me the mug, I want to hold '
                                       'the handle.")')
    sim.add_argument("--target", help="which object the person looks at: a class (mug) or an instance "
                                      "(obj3_mug); default: one with parts")
    sim.add_argument("--hold-part", help="the part the person takes it by (default: its usual part)")
    sim.add_argument("--unwilling", action="store_true", help="a person who never takes the object")
    sim.add_argument("--out", default="out/demo", help="folder for summary.png and result.json (default out/demo)")
    sim.add_argument("--hold", action="store_true", help="only the station holding its pose (no handover)")
    sim.add_argument("--duration", type=float, help="simulated seconds at most (default 45; 5 with --hold)")
    sim.add_argument("--meshcat", action="store_true", help="start Meshcat and show the simulation live")
    sim.add_argument("--record", metavar="OUT.html", help="save a static HTML replay (implies Meshcat)")
    sim.add_argument("--realtime-rate", type=float, help="target realtime rate (default 1 with --meshcat, "
                                                          "else as fast as possible)")
    sim.add_argument("--wait", action=argparse.BooleanOptionalAction, default=None,
                     help="keep Meshcat up after the run until Ctrl+C (default: when run from a terminal)")
    sim.add_argument("--quiet", action="store_true", help="no progress bar")
    sim.set_defaults(func=cmd_simulate)


def _add_render(verbs) -> None:
    """The `render` verb's flags."""
    render = verbs.add_parser("render", help="save the wrist camera's images as PNGs",
                              description="Render the wrist camera from the observation pose and save rgb.png, "
                                          "depth_mm.png (16-bit millimetres), depth_preview.png, label.png "
                                          "(ground truth, one colour per object part) and camera.json "
                                          "(intrinsics, X_WC, label names).")
    _add_scenario_flags(render)
    render.add_argument("--out", default="out/render", help="output folder (default out/render)")
    render.add_argument("--settle", type=float, default=0.0, help="simulate this long before rendering (s)")
    render.set_defaults(func=cmd_render)


def _add_scene(verbs) -> None:
    """The `scene` verb's flags."""
    scene = verbs.add_parser("scene", help="print a scene's objects as JSON",
                             description="Print the objects of the scenario's scene (or the seeded "
                                         "randomizer's): class, colour, scale, parts, mass and pose in W.")
    _add_scenario_flags(scene)
    scene.set_defaults(func=cmd_scene)


def _add_parse(verbs) -> None:
    """The `parse` verb's flags."""
    parse_verb = verbs.add_parser("parse", help="parse a command into object, part and holder",
                                  description="Parse a spoken command (as text, or --wav with a speech model) "
                                              "and print {\"object\", \"part\", \"holder\"} as JSON, null where "
                                              "absent. Exit status 1 and a one-line reason when no object is found.")
    parse_verb.add_argument("text", nargs="*", help="the command, e.g. \"hand me the mug by the handle\"")
    parse_verb.add_argument("--qa-model", metavar="PATH_OR_ID",
                            help="find the object with an extractive QA model (transformers) instead of the rules")
    parse_verb.add_argument("--wav", metavar="FILE", help="transcribe this recording first (needs --speech-model)")
    parse_verb.add_argument("--speech-model", metavar="PATH", help="a transformers Whisper model folder")
    parse_verb.set_defaults(func=cmd_parse)


def _add_gaze(verbs) -> None:
    """The `gaze` verb's flags."""
    gaze = verbs.add_parser("gaze", help="gaze from a face video or camera: track and heatmap overlay",
                            description="Run the face gaze estimator (MediaPipe head direction + iris eye model, "
                                        "or --gaze-net) and the gaze heatmap frame by frame on a video file or a "
                                        "camera; write gaze_track.csv/json and gaze_overlay.png (the final heatmap "
                                        "over the scene image; --overlay-video for every frame). The monitor, head "
                                        "calibration and face camera come from the scenario.")
    _add_scenario_flags(gaze)
    source = gaze.add_mutually_exclusive_group(required=True)
    source.add_argument("--video", metavar="FILE", help="a video of the person's face")
    source.add_argument("--camera", type=int, metavar="INDEX", help="a live camera (OpenCV index)")
    gaze.add_argument("--scene-image", metavar="PNG", help="image shown on the monitor (default: render the scene)")
    gaze.add_argument("--gaze-net", metavar="WEIGHTS.pt2", help="eye gaze from a torch network (exported program)")
    gaze.add_argument("--max-frames", type=int, help="stop after this many frames")
    gaze.add_argument("--overlay-video", action="store_true", help="also write gaze_overlay.mp4")
    gaze.add_argument("--out", default="out/gaze", help="output folder (default out/gaze)")
    gaze.set_defaults(func=cmd_gaze)


def _add_evaluate(verbs) -> None:
    """The `evaluate` verb's flags."""
    evaluate = verbs.add_parser("evaluate", help="the paper's experiments in simulation",
                                description="Run one of the paper's experiments in simulation and write "
                                            "DIR/<protocol>.json and DIR/<protocol>.md (and figures). "
                                            "gaze: Table 1 (50 scenes x 2 targets x 3 participants). "
                                            "gaze-margin: the smallest gap between two identical objects "
                                            "that gaze still tells apart, small/medium/large. "
                                            "selection: Tables 3-4 (language only, gaze only, both; z-tests) "
                                            "and the detector's precision, recall and mask IoU. grasp-preference: Table 5 (robot part, "
                                            "human part, none). stability: Table 6 in physics (lift and hold). "
                                            "e2e: whole handovers, 50 scenes x 2 requests, success and Table 7 "
                                            "timing, plots. all: every protocol and DIR/report.md. stability and "
                                            "e2e log each trial to DIR/<protocol>.trials.jsonl: an interrupted "
                                            "run resumes where it stopped.")
    evaluate.add_argument("--protocol", required=True,
                          choices=["gaze", "gaze-margin", "selection", "grasp-preference", "stability", "e2e", "all"])
    evaluate.add_argument("--scenario", metavar="FILE", help="scenario YAML (default: the shipped one)")
    evaluate.add_argument("--seed", type=int, default=0, help="base seed of the scenes and participants")
    evaluate.add_argument("--scenes", type=int, default=50,
                          help="number of scenes (gaze, selection, grasp-preference, e2e; default 50)")
    evaluate.add_argument("--trials", type=int, default=10,
                          help="trials per gap and participant (gaze-margin, default 10); per object and setting "
                               "(stability, default 3)")
    evaluate.add_argument("--classes", help="comma-separated object classes (stability; default: Table 6's 15)")
    evaluate.add_argument("--workers", type=int, default=1, help="parallel processes (stability, e2e)")
    evaluate.add_argument("--requests", type=int, default=2, help="requests per scene (e2e; default 2)")
    evaluate.add_argument("--noise-deg", type=float, help="every participant's mean angular gaze error (deg)")
    evaluate.add_argument("--out", default="out/eval", help="output folder (default out/eval)")
    evaluate.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluate.set_defaults(func=cmd_evaluate)


def _add_bench(verbs) -> None:
    """The `bench` verb's flags."""
    bench = verbs.add_parser("bench", help="print performance figures",
                             description="Benchmarks. `station`: realtime factor of a simulation with the "
                                         "wrist camera rendering colour and depth at 10 Hz, and the "
                                         "median render time per frame. `gaze`: the face gaze estimator's "
                                         "ms per frame and the heatmap's ms per sample. `language`: median "
                                         "parse latency of a command. `selection`: latency of one object selection request. `grasp`: latency "
                                         "of one grasp plan. `control`: the RMP controller's step time. `all`: "
                                         "every one of these and a whole handover, as the paper's Table 7.")
    bench.add_argument("target", choices=["station", "gaze", "language", "selection", "grasp", "control", "all"],
                       help="what to measure")
    _add_scenario_flags(bench)
    bench.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    bench.add_argument("--camera-hz", type=float, default=10.0, help="camera frame rate (default 10)")
    bench.add_argument("--json", action="store_true", help="also print the figures as one JSON line")
    bench.set_defaults(func=cmd_bench)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="handover-drake", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")

    _add_simulate(verbs)
    _add_render(verbs)
    _add_scene(verbs)
    _add_parse(verbs)
    _add_gaze(verbs)
    _add_evaluate(verbs)
    _add_bench(verbs)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ScenarioError, CatalogError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
