"""Gaze geometry (Eq. 2-3), EMA (Eq. 4), heatmap, the paper's metrics, and the GazeHeatmap system."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from handover_drake.perception.gaze import (
    GazeSmoother,
    MonitorGeometry,
    chosen_by_gaze,
    ema_step,
    gaussian_heatmap,
    heatmap_iou,
    intersect_monitor,
    is_flat,
    mass_in_box,
    miss_distance_px,
)
from handover_drake.systems.gaze_heatmap import GazeHeatmap

MONITOR = MonitorGeometry.from_lists([-0.2, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, 0.0, 0.3])
HEAD = np.array([0.0, -0.6, 0.15])
SIZE = (640, 480)


def toward(monitor, l, m, head=HEAD):
    return monitor.point(l, m) - head


def test_a_ray_to_the_monitor_centre_lands_on_the_centre_pixel():
    hit = intersect_monitor(HEAD, toward(MONITOR, 0.5, 0.5), MONITOR, SIZE)
    assert hit.ok and hit.pixel == pytest.approx((320.0, 240.0))
    assert hit.distance_m == pytest.approx(0.6)


def test_hand_computed_hit_on_the_upper_left_quarter():
    # Head 0.6 m in front of the monitor centre, looking 0.1 m left and 0.075 m up.
    hit = intersect_monitor(HEAD, [-0.1, 0.6, 0.075], MONITOR, SIZE)
    assert hit.pixel == pytest.approx((160.0, 120.0))   # l = 0.25, m = 0.75


def test_a_tilted_monitor_is_solved_in_3d():
    # Monitor leaning back 30 degrees about its bottom edge.
    tilt = np.radians(30)
    monitor = MonitorGeometry.from_lists([-0.2, 0.0, 0.0], [0.4, 0.0, 0.0],
                                         [0.0, 0.3 * np.sin(tilt), 0.3 * np.cos(tilt)])
    for l, m in [(0.1, 0.9), (0.5, 0.5), (0.8, 0.2)]:
        hit = intersect_monitor(HEAD, toward(monitor, l, m), monitor, SIZE)
        assert hit.pixel == pytest.approx((l * 640, (1 - m) * 480))


@pytest.mark.parametrize("direction, reason", [
    ([1.0, 0.0, 0.0], "parallel"),           # along the monitor's width
    ([0.0, -1.0, 0.0], "behind"),             # looking away from the monitor
    ([0.0, 0.6, 0.5], "off_screen"),          # above the top edge
    ([np.nan, 1.0, 0.0], "invalid"),
    ([0.0, 0.0, 0.0], "invalid"),
])
def test_bad_rays_have_a_reason(direction, reason):
    hit = intersect_monitor(HEAD, direction, MONITOR, SIZE)
    assert not hit.ok and hit.reason == reason and hit.pixel is None


def test_ema_recurrence():
    g = ema_step(None, np.array([100.0, 100.0]), 0.3)
    assert g == pytest.approx([100, 100])
    g = ema_step(g, np.array([200.0, 0.0]), 0.3)
    assert g == pytest.approx([130, 70])           # 0.3 * new + 0.7 * old


def test_heatmap_peak_sigma_and_normalisation():
    heatmap = gaussian_heatmap((200.0, 300.0), SIZE)
    assert heatmap.shape == (480, 640) and heatmap.sum() == pytest.approx(1.0)
    assert np.unravel_index(heatmap.argmax(), heatmap.shape) == (300, 200)
    row = heatmap[300] / heatmap[300].max()
    assert row[200 + 57] == pytest.approx(np.exp(-0.5), rel=1e-6)   # one sigma = 57 px
    column = heatmap[:, 200] / heatmap[:, 200].max()
    assert column[300 - 57] == pytest.approx(np.exp(-0.5), rel=1e-6)
    assert is_flat(gaussian_heatmap(None, SIZE)) and not is_flat(heatmap)


def test_metrics_on_a_hand_built_scene():
    from math import erf, sqrt
    heatmap = gaussian_heatmap((320.0, 240.0), SIZE)
    target, other = (300, 220, 341, 261), (450, 300, 491, 341)
    assert chosen_by_gaze(heatmap, [other, target]) == 1
    # 41 x 41 px box centred on the gaze point: (erf(20.5 / (57 sqrt 2)))^2 of the mass.
    assert mass_in_box(heatmap, target) == pytest.approx(erf(20.5 / (57 * sqrt(2))) ** 2, rel=5e-3)
    iou = heatmap_iou(heatmap, target)
    assert 0.0 < iou < 1.0
    assert heatmap_iou(heatmap, (0, 0, 640, 480)) > iou
    assert miss_distance_px((320, 240), target) == 0.0
    assert miss_distance_px((297, 264), target) == pytest.approx(np.hypot(3, 4))


def test_gaze_heatmap_system_settles_on_a_steady_gaze():
    system = GazeHeatmap(GazeSmoother(MONITOR, SIZE, beta=0.3))
    context = system.CreateDefaultContext()
    assert np.all(np.isnan(system.GetOutputPort("pixel_of_interest").Eval(context)))
    assert is_flat(system.GetOutputPort("heatmap").Eval(context))
    system.GetInputPort("head_position").FixValue(context, HEAD)
    system.GetInputPort("gaze_direction").FixValue(context, toward(MONITOR, 0.5, 0.5))
    Simulator(system, context).AdvanceTo(1.0)
    assert system.GetOutputPort("pixel_of_interest").Eval(context) == pytest.approx((320, 240), abs=1)
    heatmap = system.GetOutputPort("heatmap").Eval(context)
    assert np.unravel_index(heatmap.argmax(), heatmap.shape) == (240, 320)
    assert system.GetOutputPort("gaze_valid").Eval(context)[0] == 1.0


def test_a_bad_ray_keeps_the_estimate_and_is_flagged():
    system = GazeHeatmap(GazeSmoother(MONITOR, SIZE, beta=0.5))
    context = system.CreateDefaultContext()
    system.GetInputPort("head_position").FixValue(context, HEAD)
    system.GetInputPort("gaze_direction").FixValue(context, toward(MONITOR, 0.25, 0.75))
    simulator = Simulator(system, context)
    simulator.AdvanceTo(0.5)
    before = system.GetOutputPort("pixel_of_interest").Eval(context).copy()
    system.GetInputPort("gaze_direction").FixValue(context, [np.nan, np.nan, np.nan])
    simulator.AdvanceTo(1.0)
    assert system.GetOutputPort("pixel_of_interest").Eval(context) == pytest.approx(before)
    assert system.GetOutputPort("gaze_valid").Eval(context)[0] == 0.0
