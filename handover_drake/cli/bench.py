"""`bench`: performance figures, one target each, or all of them as the paper's Table 7."""

from __future__ import annotations

import json

from handover_drake.cli.common import add_scenario_flags, scenario_of
from handover_drake.scenario import Scenario


def add(verbs) -> None:
    """The `bench` verb's flags."""
    bench = verbs.add_parser("bench", help="print performance figures",
                             description="Benchmarks. `station`: realtime factor of a simulation with the "
                                         "wrist camera rendering colour and depth at 10 Hz, and the "
                                         "median render time per frame. `gaze`: the face gaze estimator's "
                                         "ms per frame and the heatmap's ms per sample. `language`: median "
                                         "parse latency of a command. `selection`: latency of one object "
                                         "selection request. `grasp`: latency of one grasp plan. `control`: "
                                         "the RMP controller's step time. `startup`: the demo's start-up in a fresh "
                                         "process. `episode`: the demo's whole handover Diagram, its realtime "
                                         "factor cold and warm, beside the station alone. `live`: the face camera, gaze "
                                         "estimator and monitor page in the handover Diagram. `engines`: the time the "
                                         "worker processes and a local Ray add to every trial. `all`: every one of these and a "
                                         "whole handover, as the paper's Table 7.")
    bench.add_argument("target", choices=[*TARGETS, "all"],
                       help="what to measure")
    add_scenario_flags(bench)
    bench.add_argument("--duration", type=float, default=5.0, help="simulated seconds (default 5)")
    bench.add_argument("--camera-hz", type=float, default=10.0, help="camera frame rate (default 10)")
    bench.add_argument("--json", action="store_true", help="also print the figures as one JSON line")
    bench.set_defaults(func=run)


def _grasp(result: dict) -> list[str]:
    return ["grasp bench (Algorithm 2 per request on 640x480 frames)",
            f"  with hand prediction (no part)  {result['none']['median_s'] * 1000:.0f} ms median, "
            f"{result['none']['p95_s'] * 1000:.0f} ms p95   (goal < 500 ms)",
            f"  with a stated part              {result['part']['median_s'] * 1000:.0f} ms median, "
            f"{result['part']['p95_s'] * 1000:.0f} ms p95"]


def _control(result: dict) -> list[str]:
    return [f"control bench (RmpController step: arm kinematics, RMP tree with {result['obstacles']} obstacle "
            f"spheres, inverse dynamics, payload observer; {result['steps']} steps)",
            f"  step time   {result['median_ms']:.3f} ms median, {result['p95_ms']:.3f} ms p95   (goal < 1 ms; "
            "runs at 500 Hz)"]


def _selection(result: dict) -> list[str]:
    return [f"selection bench ({result['requests']} requests on 640x480 frames: segmentation, detection, "
            "gaze scoring, part)",
            f"  latency   {result['median_s'] * 1000:.0f} ms median, {result['p95_s'] * 1000:.0f} ms p95 "
            f"(segmentation {result['segmentation_median_s'] * 1000:.0f} ms)   (goal < 300 ms)"]


def _language(result: dict) -> list[str]:
    return [f"language bench ({result['commands']} commands x 3, spaCy backend)",
            f"  parse latency   {result['median_ms']:.2f} ms median, {result['p95_ms']:.2f} ms p95   (goal < 10 ms)"]


def _gaze(result: dict) -> list[str]:
    return [f"gaze bench ({result['frames']} frames of a {result['image']} face photo, "
            f"heatmap {result['heatmap_size']})",
            f"  estimator (MediaPipe + iris model)   {result['estimator_ms_median']:.1f} ms/frame median",
            f"  heatmap (Eq. 2-4 + Gaussian)          {result['heatmap_ms_median']:.2f} ms/frame median"]


def _live(results: dict) -> list[str]:
    lines = []
    whole = results.get("handover")
    results = {name: r for name, r in results.items() if name != "handover"}
    for name, r in results.items():
        if r["page_pictures_per_s"] is not None:
            page = (f"    monitor page        {r['page_pictures_per_s']} pictures/s shown, delay "
                    f"{r['page_delay_ms_median']} ms median, {r['page_delay_ms_p95']} ms p95 (goal < 100 ms); "
                    f"drawing {r['publish_ms_median']} ms")
        else:
            page = f"    monitor page        not shown ({r['browser']})"
        estimated = f"  {name} estimator: {r['frames']} of {r['ticks']} ticks' frames estimated"
        timing = (f"    estimator           {r['estimator_ms_median']} ms/frame median, {r['estimator_ms_p95']} ms p95 "
                  "(30 Hz leaves 33 ms)")
        delay = f"    frame to heatmap    {r['frame_to_heatmap_sim_ms']} ms simulated (two ticks) + the estimator's time"
        factor = f"    realtime factor     {r['realtime_factor']:.2f} (the whole Diagram, the robot waiting; goal >= 1)"
        lines += [estimated, timing, delay, factor, page]
    first = next(iter(results.values()))
    head = (f"live bench (a face video through FaceCamera -> GazeEstimator -> heatmap in the handover Diagram, "
            f"{first['sim_s']} s simulated at {first['rate_hz']:g} Hz)")
    if whole is not None:
        lines.append(f"  a whole live handover (the estimator and the page's pictures in processes of their own, "
                     f"the page served): {whole['outcome']} ({whole['selected']}), {whole['sim_s']} s simulated in "
                     f"{whole['wall_s']} s, realtime factor {whole['realtime_factor']:.2f} (goal >= 1)")
        lines.append(f"    simulated person    {whole['simulated_person_realtime_factor']:.2f} x realtime right "
                     f"after, asking for the same object: the live handover at "
                     f"{whole['of_the_simulated_person']:.2f} of its speed")
        if whole.get("loop_realtime_factor") and whole.get("simulated_person_loop_realtime_factor"):
            lines.append(f"    simulation loop     {whole['loop_realtime_factor']:.2f} x realtime live, "
                         f"{whole['simulated_person_loop_realtime_factor']:.2f} the simulated person's (the build "
                         f"and the workers' close left out)")
        if whole.get("workers_start_s") is not None:
            lines.append(f"    workers' start      {whole['workers_start_s']:.2f} s before the build (the gaze "
                         f"worker's MediaPipe waited for, the pictures' station built beside it)")
        if whole.get("worker_pictures"):
            lines.append(f"    picture worker      {whole['worker_pictures']} pictures, {whole['picture_ms_median']} "
                         f"ms median, {whole['picture_ms_p95']} ms p95 from a request to its JPEG (render, draw, "
                         f"encode)")
    return [head, *lines]


def _startup(result: dict) -> list[str]:
    head = (f"start-up bench (the demo in a fresh process, median of {result['repeats']}; on {result['allocator']}'s "
            "allocator)")
    total = f"  to the first step   {result['total_s']:.2f} s   (goal < 3 s; the first run {result['first_total_s']:.2f} s)"
    parts = (f"  imports {result['imports_s']:.2f} s, the Diagram's build {result['build_s']:.2f} s, its first step "
             f"{result['first_step_s']:.2f} s (the rest: the interpreter); the exit after it {result['exit_s']:.2f} s")
    return [head, total, parts]


def _episode(result: dict) -> list[str]:
    cold, warm = result["cold"], result["warm"]
    loads = ("the detector's model and the parser's spaCy" if cold["spacy_loaded"]
             else "the detector's model; its command was parsed before on this machine")
    return [(f"episode bench (the demo's handover Diagram to its end: {result['request']}; the camera at 10 Hz; "
             f"on {result['allocator']}'s allocator)"),
            f"  warm   realtime factor {warm['realtime_factor']:.2f}   ({warm['sim_s']:.1f} s simulated in "
            f"{warm['wall_s']:.1f} s; ended {warm['phase']})   (goal >= 1)",
            f"  cold   realtime factor {cold['realtime_factor']:.2f}   ({cold['wall_s']:.1f} s: the first request "
            f"also loads {loads})",
            f"  the station alone (physics, camera) {result['station_wall_s']:.1f} s, realtime factor "
            f"{result['station_realtime_factor']:.2f}; the systems' own time {result['systems_s']:.1f} s"]


def _engines(result: dict) -> list[str]:
    lines = [(f"engines bench ({result['trials']} trials that do nothing, {result['workers']} workers: what an "
              "engine adds to every trial)")]
    for name in ("processes", "ray"):
        r = result.get(name, {})
        lines.append(f"  {name:<10} {r['error']}" if "error" in r else
                     (f"  {name:<10} {r['ms_per_trial']:.2f} ms a trial ({r['trials_per_s']:.0f} trials/s); "
                      f"start {r['start_s']:.1f} s"))
    return lines


def _station(result: dict) -> list[str]:
    return [f"station bench ({result['objects']} objects, {result['sim_time_s']} s simulated, "
            f"camera at {result['camera_hz']} Hz: colour + depth)",
            f"  realtime factor     {result['realtime_factor']:.2f}   (goal >= 1)",
            f"  wall time           {result['wall_time_s']:.2f} s",
            f"  render per frame    {result['render_ms_median']:.1f} ms median "
            f"({result['frames']} frames; first {result['render_ms_first']:.1f} ms)",
            f"  build               {result['build_s']:.2f} s"]


def _measure(target: str, scenario: Scenario, args) -> dict:
    from handover_drake.evaluation import benchmarks as b

    if target == "station":
        return b.bench_station(scenario, args.duration, args.camera_hz)
    if target == "live":
        return {"synchronous": b.bench_live(scenario, args.duration),
                "asynchronous": b.bench_live(scenario, args.duration, asynchronous=True),
                "asynchronous, in its own process": b.bench_live(scenario, args.duration, asynchronous=True,
                                                                 gaze_process=True),
                "handover": b.bench_live_handover(scenario)}
    if target == "language":
        return b.bench_language()
    if target == "startup":
        return b.bench_startup()
    if target == "episode":
        return b.bench_episode(scenario, args.camera_hz)
    if target == "engines":
        return b.bench_engines()
    return getattr(b, f"bench_{target}")(scenario)


TARGETS = {"startup": _startup, "episode": _episode, "station": _station, "live": _live, "gaze": _gaze, "language": _language, "selection": _selection, "grasp": _grasp,
           "control": _control, "engines": _engines}      # what each measures is `evaluation/benchmarks.bench_<target>`


def run(args) -> int:
    scenario = scenario_of(args)
    if args.target == "all":
        return _bench_all(args, scenario)
    result = _measure(args.target, scenario, args)
    print("\n".join(TARGETS[args.target](result)))
    if args.json:
        print(json.dumps(result))
    return 0


def _bench_all(args, scenario: Scenario) -> int:
    """Every benchmark, then one whole handover: Table 7's stages on this machine."""
    from handover_drake.evaluation.episode import run_episode

    figures = {target: _measure(target, scenario, args) for target in ("language", "gaze", "selection", "grasp",
                                                                       "control")}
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


