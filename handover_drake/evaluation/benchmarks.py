"""Benchmarks: the figures `handover-drake bench <target>` prints (never asserted by tests).

Each function builds what it measures, warms it up, times it with `time.perf_counter`
and returns plain numbers.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from handover_drake.scenario import Scenario, with_overrides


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


def bench_episode(scenario: Scenario, camera_hz: float = 10.0) -> dict:
    """The demo's whole handover Diagram (the simulated person, the robot's side, the station with its camera)
    run to its end twice in this process: `cold`, the first, pays for the models a request loads on first use
    (the detector's, the templates, and the parser's spaCy for a command not parsed before on this machine,
    `language.ParseStore`; `spacy_loaded` says whether it was) inside the run; `warm`, the second, finds them loaded,
    as every episode after an evaluation worker's first does. Beside them the station alone (the physics and
    the camera, `bench_station`) over the same simulated time: what is left is the systems' own time."""
    from handover_drake.allocator import in_use
    from handover_drake.diagram import build_handover_diagram, default_request
    from handover_drake.episode import simulate_episode
    from handover_drake.person.scene_truth import render_view

    view = render_view(scenario)
    request = default_request(scenario, view)
    runs = {}
    for name in ("cold", "warm"):
        build = time.perf_counter()
        handover = build_handover_diagram(scenario, request, view=view)
        start = time.perf_counter()
        simulator = simulate_episode(handover)
        wall = time.perf_counter() - start
        sim_s = simulator.get_context().get_time()
        phase = handover.supervisor.state(handover.supervisor.GetMyContextFromRoot(simulator.get_context())).phase
        runs[name] = {"sim_s": round(sim_s, 2), "wall_s": round(wall, 2), "realtime_factor": round(sim_s / wall, 3),
                      "build_s": round(start - build, 2), "phase": phase,
                      "spacy_loaded": sys.modules.get("spacy") is not None}
    station = bench_station(scenario, runs["warm"]["sim_s"], camera_hz)
    return {"request": f"{request.command} ({request.target})", "allocator": in_use(), **runs,
            "station_wall_s": station["wall_time_s"], "station_realtime_factor": station["realtime_factor"],
            "systems_s": round(runs["warm"]["wall_s"] - station["wall_time_s"], 2)}


def bench_gaze(scenario: Scenario, frames: int = 60) -> dict:
    """Estimator ms per frame on a real face photo; heatmap ms (intersection + EMA + Gaussian)."""
    from skimage import data

    from handover_drake.gaze_tracking import make_estimator, make_smoother

    face = data.astronaut()
    estimator = make_estimator(scenario)
    smoother = make_smoother(scenario)
    estimator.estimate(face)                       # warm-up
    times, heat = [], []
    state = smoother.initial_state()
    for _ in range(frames):
        start = time.perf_counter()
        estimate = estimator.estimate(face)
        middle = time.perf_counter()
        state, _ = smoother.step(state, estimate.head_position, estimate.gaze_direction)
        smoother.heatmap(state)
        end = time.perf_counter()
        times.append(middle - start)
        heat.append(end - middle)
    estimator.close()
    return {"frames": frames, "estimator_ms_median": round(1000 * statistics.median(times), 2),
            "heatmap_ms_median": round(1000 * statistics.median(heat), 3),
            "image": f"{face.shape[1]}x{face.shape[0]}",
            "heatmap_size": f"{scenario.camera.width}x{scenario.camera.height}"}


def bench_selection(scenario: Scenario, scenes: int = 8) -> dict:
    """Latency of one selection request (segmentation + detection + Algorithm 1) on 640 x 480 frames."""
    from handover_drake.messages import ParsedCommand
    from handover_drake.perception.detector import CatalogDetector
    from handover_drake.perception.gaze import gaussian_heatmap
    from handover_drake.perception.segmentation import segment
    from handover_drake.perception.selection import select_object
    from handover_drake.person.scene_truth import camera_frame
    from handover_drake.settings import intrinsics

    detector = CatalogDetector()
    frames = [camera_frame(with_overrides(scenario, seed=900 + k)) for k in range(scenes)]
    K = intrinsics(scenario)
    command = ParsedCommand("give me the mug by the handle", "mug", "handle", "human")
    heatmap = gaussian_heatmap((320.0, 240.0), (scenario.camera.width, scenario.camera.height))
    select_object(segment(*frames[0][:2], K, frames[0][3]), heatmap, command, detector)     # warm-up
    times, segment_times = [], []
    for rgb, depth, _, X_WC, _ in frames * 3:
        start = time.perf_counter()
        segmentation = segment(rgb, depth, K, X_WC)
        middle = time.perf_counter()
        select_object(segmentation, heatmap, command, detector)
        times.append(time.perf_counter() - start)
        segment_times.append(middle - start)
    return {"requests": len(times), "median_s": round(statistics.median(times), 3),
            "p95_s": round(float(np.percentile(times, 95)), 3),
            "segmentation_median_s": round(statistics.median(segment_times), 3)}


def bench_grasp(scenario: Scenario, scenes: int = 6) -> dict:
    """Algorithm 2 latency per request (with hand prediction in the 'none' setting), 640 x 480 frames."""
    from handover_drake.grasping.kernels import compile_kernels
    from handover_drake.grasping.planner import plan_grasp
    from handover_drake.messages import ParsedCommand
    from handover_drake.perception.detector import CatalogDetector
    from handover_drake.perception.gaze import gaussian_heatmap
    from handover_drake.perception.segmentation import segment
    from handover_drake.perception.selection import select_object
    from handover_drake.perception.template_fit import warm_up
    from handover_drake.person.scene_truth import camera_frame, objects_in_view
    from handover_drake.settings import intrinsics, planner_config

    detector, config, K = CatalogDetector(), planner_config(scenario), intrinsics(scenario)
    warm_up()                    # the class templates and compiled kernels, as the GraspPlanner system loads them
    compile_kernels()
    times = {"none": [], "part": []}
    for k in range(scenes):
        rgb, depth, labels, X_WC, station = camera_frame(with_overrides(scenario, seed=950 + k))
        segmentation = segment(rgb, depth, K, X_WC)
        for obj in objects_in_view(station, labels)[:3]:
            heatmap = gaussian_heatmap(tuple(obj.centroid), (K.width, K.height))
            name = obj.class_name.replace("_", " ")
            part = next(iter(obj.part_masks))
            for key, command in (("none", ParsedCommand("", name)), ("part", ParsedCommand("", name, part, "human"))):
                selection = select_object(segmentation, heatmap, command, detector)
                start = time.perf_counter()
                plan_grasp(selection, segmentation, config)
                times[key].append(time.perf_counter() - start)
    return {key: {"median_s": round(statistics.median(v[1:]), 3), "p95_s": round(float(np.percentile(v[1:], 95)), 3),
                  "requests": len(v) - 1} for key, v in times.items()}


def bench_language(repeats: int = 3) -> dict:
    """Median parse latency over the test corpus of commands (spaCy backend, warm)."""
    from handover_drake.perception.language import default_parser

    texts = COMMANDS_FOR_BENCH
    parser = default_parser()
    parser(texts[0])
    times = []
    for _ in range(repeats):
        for text in texts:
            start = time.perf_counter()
            parser(text)
            times.append(time.perf_counter() - start)
    return {"commands": len(texts), "parses": len(times),
            "median_ms": round(1000 * statistics.median(times), 2),
            "p95_ms": round(1000 * float(np.percentile(times, 95)), 2)}


COMMANDS_FOR_BENCH = [
    "Give me the wooden hammer.", "Hand over the cup to me.", "Pass the toy plane over.", "I want the orange",
    "Hand me the mustard bottle by grabbing the tip.", "Grab the screwdriver's shaft.",
    "Deliver me the frying pan so I can hold the handle.", "I want to hold the apple by the stem.",
    "Give me the knife by its handle.", "could you please pass me the red mug so that i can hold the handle",
    "Hand me the scissors and don't grab the handles.", "um can you like bring the spray bottle from the table",
]


def bench_control(scenario: Scenario, steps: int = 2000) -> dict:
    """RmpController step time (its compiled `step`, as the Diagram runs it: snapshot + payload observer + RMP
    resolve + inverse dynamics) along a reaching motion, with the person's spheres and 30 scene spheres as
    obstacles."""
    from handover_drake.arm_model import ArmModel
    from handover_drake.messages import Obstacle
    from handover_drake.rmp.policy import HandoverPolicy
    from handover_drake.systems.rmp_controller import RmpController

    arm = ArmModel.for_scenario(scenario)
    q0 = np.asarray(scenario.robot.observation_q, float)
    controller = RmpController(arm, HandoverPolicy(arm.lower, arm.upper, posture_q=q0))
    X_WD = arm.grasp_pose(q0)
    X_WD[:3, 3] += [0.1, 0.15, -0.4]
    rng = np.random.default_rng(0)
    obstacles = tuple(Obstacle(np.array([0.45, 0.0, 0.05]) + rng.uniform(-0.2, 0.2, 3) * [1, 1, 0.2], 0.04)
                      for _ in range(30)) + (Obstacle(np.array([0.35, 0.7, 0.15]), 0.06, "person", "hand"),
                                             Obstacle(np.array([0.35, 1.1, 0.25]), 0.18, "person", "body"))
    q, v, integral, qdd, observer = q0.copy(), np.zeros(6), np.zeros(12), np.zeros(6), None
    times = []
    for _ in range(steps):
        start = time.perf_counter()
        _, _, integral, qdd, observer = controller.step(np.concatenate([q, v]), X_WD, obstacles, None, integral,
                                                         qdd, observer)
        times.append(time.perf_counter() - start)
        v = v + qdd * 0.002
        q = q + v * 0.002
    return {"steps": steps, "median_ms": round(1000 * statistics.median(times), 3),
            "p95_ms": round(1000 * float(np.percentile(times, 95)), 3), "obstacles": len(obstacles)}


class _TimedCore:
    """A gaze estimator core that times each frame (wall), for `bench_live`."""

    def __init__(self, core):
        self.core, self.times_s = core, []

    def estimate(self, rgb):
        start = time.perf_counter()
        estimate = self.core.estimate(rgb)
        if rgb is not None:
            self.times_s.append(time.perf_counter() - start)
        return estimate

    def close(self):
        self.core.close()


def _headless_browser():
    """Debian's chromium under Selenium, or None (with why) where it is missing."""
    import shutil
    import tempfile

    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        return None, "selenium is not installed"
    if not (shutil.which("chromium") and shutil.which("chromedriver")):
        return None, "no chromium / chromedriver"
    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium")
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--disable-dev-shm-usage", f"--user-data-dir={tempfile.mkdtemp(prefix='handover-bench-')}"):
        options.add_argument(flag)
    return webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options), ""


def bench_live(scenario: Scenario, duration_s: float = 5.0, asynchronous: bool = False,
               gaze_process: bool = False) -> dict:
    """The live front end in the handover Diagram: a face video (the astronaut photo turning) through the
    FaceCamera, the GazeEstimator and the heatmap, the monitor page published at 10 Hz and, where Debian's
    chromium is installed, shown in a headless browser. Estimator ms per frame (median, p95), the frame to
    heatmap delay in simulated time, the Diagram's realtime factor (no command: the robot waits), the
    page's pictures a second and the delay from a picture made to it shown. `asynchronous`: the
    estimator on its worker thread (as `live --camera` runs it); `gaze_process`: the estimator's work in a
    process of its own (`gaze_worker`), the thread waiting on it (its time a frame includes the pipe's)."""
    import dataclasses

    from pydrake.systems.analysis import Simulator
    from skimage import data

    from handover_drake.diagram import build_handover_diagram
    from handover_drake.gaze_tracking import turned_face
    from handover_drake.live import make_live_person
    from handover_drake.monitor.server import MonitorServer

    face = data.astronaut()
    frames = [turned_face(face, 15.0 * np.sin(2 * np.pi * k / 90.0)) for k in range(round(duration_s * 30.0) + 30)]
    person = make_live_person(scenario, frames=frames, asynchronous_gaze=asynchronous, gaze_process=gaze_process)
    timed = _TimedCore(person.gaze)
    person = dataclasses.replace(person, gaze=timed)
    server = MonitorServer()
    browser, why = _headless_browser()
    try:
        start = time.perf_counter()
        handover = build_handover_diagram(scenario, person=person, monitor=server)
        build_s = time.perf_counter() - start
        simulator = Simulator(handover.diagram)
        simulator.Initialize()
        if browser is not None:
            browser.get(server.url)
        start = time.perf_counter()
        simulator.AdvanceTo(duration_s)
        wall = time.perf_counter() - start
        time.sleep(0.3)                             # the last pictures reach the browser
        shown = len(server.delays_s)
    finally:
        if browser is not None:
            browser.quit()
        server.close()
        handover.user.estimator.close()
        timed.close()
    publisher = handover.diagram.GetSubsystemByName("monitor_publisher")
    times = sorted(timed.times_s)
    delays = sorted(server.delays_s)
    period = 1.0 / scenario.gaze.rate_hz
    return {"asynchronous": asynchronous, "gaze_process": gaze_process, "sim_s": duration_s, "wall_s": round(wall, 2),
            "realtime_factor": round(duration_s / wall, 3), "ticks": round(duration_s * scenario.gaze.rate_hz),
            "build_s": round(build_s, 2), "frames": len(times), "rate_hz": scenario.gaze.rate_hz,
            "estimator_ms_median": round(1000 * statistics.median(times), 1),
            "estimator_ms_p95": round(1000 * times[int(0.95 * (len(times) - 1))], 1),
            # the camera's frame reaches the estimator one tick later and its ray the heatmap one more
            "frame_to_heatmap_sim_ms": round(1000 * 2 * period, 1),
            "publish_ms_median": round(1000 * statistics.median(publisher.publish_s), 1),
            "page_pictures": shown, "page_pictures_per_s": round(shown / wall, 1) if browser is not None else None,
            "page_delay_ms_median": round(1000 * statistics.median(delays), 1) if delays else None,
            "page_delay_ms_p95": round(1000 * delays[int(0.95 * (len(delays) - 1))], 1) if delays else None,
            "browser": "chromium (headless)" if browser is not None else f"none: {why}"}


class _LoopClock:
    """A `simulate_episode` progress callback keeping the simulation loop's first and last (wall, simulated)
    times: its realtime factor without the build and the workers' close."""

    def __init__(self):
        self.first: tuple[float, float] | None = None
        self.last: tuple[float, float] | None = None

    def __call__(self, t: float, phase: str) -> None:
        now = (time.perf_counter(), t)
        self.first = self.first or now
        self.last = now

    @property
    def factor(self) -> float | None:
        if self.first is None or self.last[0] <= self.first[0]:
            return None
        return (self.last[1] - self.first[1]) / (self.last[0] - self.first[0])


def bench_live_handover(scenario: Scenario, gaze_process: bool = True, max_s: float = 40.0) -> dict:
    """A whole live handover as `live --camera` runs it, with the face video of `bench_live` turned toward the
    scenario's right and "hand me the banana" said 3 s in: the estimator asynchronous (with `gaze_process`, in
    its own process and the page's pictures in another, both started before the build and the gaze one waited
    for, as `live --camera` does), the monitor page served; simulated time over wall time from the build to the
    end and over the simulation loop alone, beside the simulated person's episode asking for the object chosen,
    right after (`run_episode`: also from the build to the end)."""
    from skimage import data

    from handover_drake.diagram import request_for_target
    from handover_drake.evaluation.episode import run_episode
    from handover_drake.evaluation.live import run_live
    from handover_drake.gaze_tracking import turned_face
    from handover_drake.live import make_live_person, start_workers
    from handover_drake.monitor.server import MonitorServer
    from handover_drake.person.scene_truth import render_view

    face = data.astronaut()
    frames = [turned_face(face, -12.0 * min(1.0, k / 30.0)) for k in range(round(30 * max_s))]
    launched = time.perf_counter()
    person = make_live_person(scenario, frames=frames, command="hand me the banana", asynchronous_gaze=True,
                              gaze_process=gaze_process)
    pictures = start_workers(person, scenario) if gaze_process else None
    workers_s = time.perf_counter() - launched
    server, live_loop = MonitorServer(), _LoopClock()
    try:
        result, _, simulator = run_live(scenario, person, monitor=server, max_s=max_s, progress=live_loop,
                                        picture_process=pictures or False)
    finally:
        server.close()
    sim_s = simulator.get_context().get_time()
    made = sorted(pictures.made_s) if pictures else []
    # The simulated person's episode asking for what the live one chose, right after (the machine's speed moves by
    # half within minutes here: the two side by side say what the live front end costs).
    request = request_for_target(render_view(scenario), result.selected_instance, scenario)
    simulated_loop = _LoopClock()
    simulated, _, _ = run_episode(scenario, request, progress=simulated_loop)
    live_factor, simulated_factor = sim_s / result.wall_s, simulated.sim_s / simulated.wall_s
    return {"gaze_process": gaze_process, "sim_s": round(sim_s, 2), "wall_s": result.wall_s,
            "workers_start_s": round(workers_s, 2) if gaze_process else None,
            "realtime_factor": round(live_factor, 3), "outcome": result.outcome,
            "loop_realtime_factor": _rounded(live_loop.factor),
            "simulated_person_realtime_factor": round(simulated_factor, 3),
            "simulated_person_loop_realtime_factor": _rounded(simulated_loop.factor),
            "of_the_simulated_person": round(live_factor / simulated_factor, 3),
            "selected": result.selected_instance, "worker_pictures": len(made),
            "picture_ms_median": round(1000 * statistics.median(made), 1) if made else None,
            "picture_ms_p95": round(1000 * made[int(0.95 * (len(made) - 1))], 1) if made else None}


def _rounded(value: float | None, digits: int = 3) -> float | None:
    return None if value is None else round(value, digits)


STARTUP_PROBE = """
import json, sys, time
t0 = time.perf_counter()
from handover_drake.diagram import build_handover_diagram
from handover_drake.scenario import load_scenario
from pydrake.systems.analysis import Simulator
t1 = time.perf_counter()
handover = build_handover_diagram(load_scenario())
t2 = time.perf_counter()
simulator = Simulator(handover.diagram)
simulator.Initialize()
simulator.AdvanceTo(0.002)
t3 = time.perf_counter()
stepped = time.time()
from handover_drake.allocator import in_use
print(json.dumps({"stepped_at": stepped, "imports_s": t1 - t0, "build_s": t2 - t1, "first_step_s": t3 - t2,
                  "allocator": in_use()}))
sys.stdout.flush()
"""


def bench_startup(repeats: int = 3) -> dict:
    """Start-up of the demo in a fresh process: from its launch (the interpreter, the imports, the handover
    Diagram's build: models, templates, compiled kernels) to the end of its first step, read on the wall
    clock the two processes share; the process's exit after it (freeing Drake's and numba's objects, 0.5 s)
    is reported on its own, not as start-up. The median of `repeats` runs (the first run on a machine also
    fills the caches: the kernels, the class templates)."""
    import json
    import subprocess

    runs = []
    for _ in range(repeats):
        launched = time.time()
        done = subprocess.run([sys.executable, "-c", STARTUP_PROBE], capture_output=True, text=True, check=True)
        ended = time.time()
        probe = json.loads(done.stdout.strip().splitlines()[-1])
        stepped = probe.pop("stepped_at")
        runs.append({**probe, "total_s": stepped - launched, "exit_s": ended - stepped})
    return {"repeats": repeats, **{key: round(statistics.median(r[key] for r in runs), 2) for key in runs[0]
                                   if key != "allocator"},
            "first_total_s": round(runs[0]["total_s"], 2), "allocator": runs[0]["allocator"]}


def _no_op_trial(spec: dict) -> dict:
    return {"success": True, "k": spec["k"]}


def bench_engines(trials: int = 200, workers: int = 2) -> dict:
    """What an engine adds to each trial: `trials` trials that do nothing, on a `ProcessEngine` and (where the
    `cluster` extra is installed) a local Ray, `workers` CPUs each, logged as `run_trials` logs them: the
    engine's start (the pool's processes spawned, Ray started) and the wall time a trial, from the first
    submitted to the last logged (a real trial's own work adds to it, divided among the workers)."""
    import importlib.util
    import tempfile
    from pathlib import Path

    from handover_drake.evaluation.trials import (
        RAY_EXTRA,
        ProcessEngine,
        RayEngine,
        engine,
        run_trials,
    )

    specs = [{"k": k} for k in range(trials)]
    out = {"trials": trials, "workers": workers}
    makers = {"processes": lambda: ProcessEngine(workers), "ray": lambda: RayEngine(num_cpus=workers)}
    if importlib.util.find_spec("ray") is None:       # not installed: say so, measure the rest
        makers.pop("ray")
        out["ray"] = {"error": RAY_EXTRA}
    for name, make in makers.items():
        with tempfile.TemporaryDirectory() as scratch:
            start = time.perf_counter()
            with engine(make()):
                run_trials(specs[:workers], _no_op_trial, Path(scratch) / "warm.jsonl", progress=False)
                started = time.perf_counter()
                run_trials(specs, _no_op_trial, Path(scratch) / "trials.jsonl", progress=False)
                done = time.perf_counter()
            out[name] = {"start_s": round(started - start, 2),
                         "ms_per_trial": round(1000 * (done - started) / trials, 2),
                         "trials_per_s": round(trials / (done - started), 1)}
    return out
