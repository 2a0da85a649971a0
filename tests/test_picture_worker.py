"""The monitor page's pictures made in a process of their own (`monitor.picture_worker`): the same pictures as
the simulation's own, through the Diagram, and the simulation's own again when the worker cannot make them."""

import dataclasses
import os
import signal

import cv2
import numpy as np
from conftest import wait_for
from pydrake.systems.analysis import Simulator

from handover_drake.diagram import build_handover_diagram
from handover_drake.images import jpeg, summary_image
from handover_drake.monitor.picture_worker import (
    PictureMaker,
    PictureRecipe,
    PictureRequest,
    ProcessPictures,
)
from handover_drake.settings import intrinsics
from handover_drake.station import build_station


def decoded(data: bytes) -> np.ndarray:
    return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR).astype(int)


class PictureSink:
    def __init__(self):
        self.pictures = []

    def publish_frame(self, jpeg_bytes, frame, info):
        self.pictures.append((frame, info["t_sim"], decoded(jpeg_bytes)))

    def publish_status(self, status):
        pass


@dataclasses.dataclass(frozen=True)
class NoStation:
    def __call__(self):
        raise FileNotFoundError("no such catalog")


def test_the_worker_process_draws_the_picture_the_simulation_would_from_the_plant_positions(small_scenario):
    station = build_station(small_scenario)
    context = station.diagram.CreateDefaultContext()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    q = station.plant.GetPositions(plant_context).copy()
    q[:6] += [0.3, -0.2, 0.1, 0.0, 0.2, 0.0]                      # the arm turned: the wrist camera with it
    station.plant.SetPositions(plant_context, q)
    rgb = np.array(station.diagram.GetOutputPort("camera.rgb_image").Eval(context).data[:, :, :3])
    X_WC = station.diagram.GetOutputPort("camera.X_WC").Eval(context).GetAsMatrix4()
    here = decoded(jpeg(summary_image(rgb, None, None, None, X_WC, intrinsics(small_scenario), ["a caption"], None)))
    request = PictureRequest(q, None, None, None, ["a caption"], None)
    pictures, shown = ProcessPictures(PictureRecipe(small_scenario)), []
    try:
        wait_for(pictures.started, timeout_s=120.0)
        pictures.submit(request, shown.append)
        wait_for(lambda: shown, timeout_s=30.0)
        assert pictures.worker.pid and pictures.usable
    finally:
        pictures.close()
    there = decoded(shown[0])
    assert here.shape == there.shape == (480 + 30, 640, 3)
    assert np.abs(here - there).mean() < 0.5
    maker = PictureMaker(small_scenario)                          # in this process: the same, and it moved
    still = decoded(maker.picture(dataclasses.replace(request, positions=station.plant.GetPositions(
        station.plant.CreateDefaultContext()))))
    assert np.abs(decoded(maker.picture(request)) - here).mean() < 0.5 and np.abs(still - here).mean() > 5.0
    maker.picture(request)
    assert maker.renders == 2                                     # the same positions: the last rendering


def test_in_the_diagram_the_pictures_come_from_the_worker_once_it_has_started(default_scenario):
    sink = PictureSink()
    handover = build_handover_diagram(default_scenario, monitor=sink, picture_process=True)
    publisher = handover.publisher
    simulator = Simulator(handover.diagram)
    try:
        simulator.AdvanceTo(0.05)
        wait_for(publisher.pictures.started, timeout_s=120.0)
        before = publisher.renders
        for k in range(1, 6):
            simulator.AdvanceTo(0.05 + 0.1 * k)
            wait_for(lambda: not publisher.pictures.busy, timeout_s=30.0)
    finally:
        publisher.close()
    assert publisher.renders == before                            # none drawn in the simulation's step
    frames = [frame for frame, _, _ in sink.pictures]
    assert len(frames) >= 6 and frames == sorted(frames)
    assert sink.pictures[-1][1] >= 0.5 and sink.pictures[-1][2].shape == (480 + 52, 640, 3)


def test_a_worker_started_ahead_is_the_one_the_diagram_makes_its_pictures_with(default_scenario):
    pictures, sink = ProcessPictures(PictureRecipe(default_scenario)), PictureSink()
    try:
        wait_for(pictures.started, timeout_s=120.0)               # as `live --camera` starts it, before the build
        handover = build_handover_diagram(default_scenario, monitor=sink, picture_process=pictures)
        publisher, simulator = handover.publisher, Simulator(handover.diagram)
        for k in range(3):
            simulator.AdvanceTo(0.05 + 0.1 * k)
            wait_for(lambda: not pictures.busy, timeout_s=30.0)
    finally:
        pictures.close()
    assert publisher.pictures is pictures and publisher.renders == 0
    assert len(pictures.made_s) == len(sink.pictures) == 3 and pictures.worker.exited


def test_a_worker_that_cannot_start_leaves_the_pictures_to_the_simulation_and_says_so_once(default_scenario,
                                                                                            capsys):
    sink = PictureSink()
    handover = build_handover_diagram(default_scenario, monitor=sink)
    publisher = handover.publisher
    publisher._pictures = ProcessPictures(NoStation())
    simulator = Simulator(handover.diagram)
    try:
        wait_for(lambda: publisher.pictures.worker.exited, timeout_s=60.0)
        simulator.AdvanceTo(0.55)
    finally:
        publisher.close()
    assert len(sink.pictures) == 6 and publisher.renders >= 1 and not publisher.pictures.usable
    err = capsys.readouterr().err
    assert err.count("picture worker process could not start: FileNotFoundError: no such catalog") == 1


def test_a_worker_killed_mid_run_leaves_the_pictures_to_the_simulation_and_says_so_once(default_scenario, capsys):
    sink = PictureSink()
    handover = build_handover_diagram(default_scenario, monitor=sink, picture_process=True)
    publisher, simulator = handover.publisher, Simulator(handover.diagram)
    try:
        simulator.AdvanceTo(0.05)
        wait_for(publisher.pictures.started, timeout_s=120.0)
        simulator.AdvanceTo(0.25)
        wait_for(lambda: not publisher.pictures.busy, timeout_s=30.0)
        os.kill(publisher.pictures.worker.pid, signal.SIGKILL)
        wait_for(lambda: publisher.pictures.worker.exited)
        simulator.AdvanceTo(0.35)                                 # this picture finds the worker gone
        wait_for(lambda: not publisher.pictures.busy, timeout_s=30.0)
        before, renders = len(sink.pictures), publisher.renders
        simulator.AdvanceTo(0.85)
    finally:
        publisher.close()
    assert not publisher.pictures.usable
    assert len(sink.pictures) - before == 5 and publisher.renders > renders   # every period's, from the step
    assert capsys.readouterr().err.count("the pictures are drawn in the simulation's step") == 1
