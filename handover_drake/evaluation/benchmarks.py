"""Benchmarks: the figures `handover-drake bench <target>` prints (never asserted by tests).

Each function builds what it measures, warms it up, times it with `time.perf_counter`
and returns plain numbers.
"""

from __future__ import annotations

import statistics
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
    """RmpController step time (snapshot + RMP resolve + inverse dynamics) along a reaching motion,
    with the person's spheres and 30 scene spheres as obstacles."""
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
        _, _, integral, qdd, observer = controller.torques(np.concatenate([q, v]), X_WD, obstacles, None, integral,
                                                           qdd, observer)
        times.append(time.perf_counter() - start)
        v = v + qdd * 0.002
        q = q + v * 0.002
    return {"steps": steps, "median_ms": round(1000 * statistics.median(times), 3),
            "p95_ms": round(1000 * float(np.percentile(times, 95)), 3), "obstacles": len(obstacles)}
