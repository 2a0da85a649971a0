"""`calibrate`: fit your gaze calibration (head position and gaze offset) by looking at targets on the page."""

from __future__ import annotations

import sys
import time

import numpy as np

from handover_drake.cli.common import add_scenario_flags, scenario_of

LARGE_RESIDUAL_DEG = 3.0       # a residual above this: the estimate did not follow the targets


def add(verbs) -> None:
    """The `calibrate` verb's flags."""
    calibrate = verbs.add_parser(
        "calibrate", help="fit your gaze calibration: look at 5 or 9 targets on the monitor page",
        description="Show targets one after another on the monitor page (its URL is printed; put it full screen "
                    "on the monitor the scenario describes), record your gaze rays from the face camera while "
                    "you look at each, and fit the head position and a gaze offset in the monitor frame (what "
                    "the paper takes as known). Writes a YAML that `live --calibration FILE` reads and prints "
                    "the residual in pixels and degrees. --face-video takes a recorded face in place of the "
                    "camera (its frames follow the targets' schedule at its frame rate).")
    add_scenario_flags(calibrate)
    source = calibrate.add_mutually_exclusive_group(required=True)
    source.add_argument("--camera", type=int, metavar="N", help="a webcam, by its OpenCV index")
    source.add_argument("--face-video", metavar="FILE", help="a recorded face instead of the camera")
    calibrate.add_argument("--targets", type=int, choices=(5, 9), default=9, help="how many targets (default 9)")
    calibrate.add_argument("--seconds-per-target", type=float, default=2.5, metavar="S",
                           help="how long each target shows (default 2.5 s; the first second is not recorded)")
    calibrate.add_argument("--out", default="out/calibration.yaml", help="the calibration file to write")
    calibrate.add_argument("--page", action="store_true", default=None,
                           help="serve the targets on the monitor page (default with --camera)")
    calibrate.add_argument("--page-port", type=int, default=8600, metavar="PORT", help="the page's port (8600)")
    calibrate.set_defaults(func=run)


def target_picture(image_size, pixel, k: int, count: int) -> bytes:
    import cv2

    width, height = image_size
    image = np.full((height, width, 3), 40, np.uint8)
    u, v = round(pixel[0]), round(pixel[1])
    cv2.circle(image, (u, v), 14, (255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(image, (u, v), 4, (220, 30, 30), -1, cv2.LINE_AA)
    cv2.putText(image, f"look at the dot ({k + 1} of {count})", (12, height - 14), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                (200, 200, 200), 1, cv2.LINE_AA)
    return cv2.imencode(".jpg", image[:, :, ::-1])[1].tobytes()


def run(args) -> int:
    from handover_drake.gaze_tracking import make_estimator
    from handover_drake.perception.calibration import (
        fit_calibration,
        record_rays,
        target_pixels,
    )
    from handover_drake.perception.face_gaze import FaceModelError
    from handover_drake.settings import monitor_of
    from handover_drake.systems.face_camera import FrameSource

    scenario = scenario_of(args)
    image_size = (scenario.camera.width, scenario.camera.height)
    try:
        source = FrameSource(args.camera if args.camera is not None else args.face_video)
        estimator = make_estimator(scenario)
    except (FileNotFoundError, FaceModelError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    per_target = max(2, round(args.seconds_per_target * source.rate_hz))
    settle = min(per_target - 1, round(1.0 * source.rate_hz))
    targets = target_pixels(args.targets, image_size)
    monitor = None
    if args.page or (args.page is None and args.camera is not None):
        from handover_drake.monitor.server import MonitorServer

        try:
            monitor = MonitorServer(port=args.page_port, title="handover_drake calibration")
        except OSError:
            monitor = MonitorServer(port=0, title="handover_drake calibration")
        print(f"monitor page: {monitor.url}  (full screen on the monitor; look at each dot)")
        if source.is_camera:
            time.sleep(3.0)                         # time to open the page

    def show(k, pixel):
        if monitor is not None:
            monitor.publish_frame(target_picture(image_size, pixel, k, len(targets)), k + 1)
            monitor.publish_status({"phase": f"calibration: target {k + 1} of {len(targets)}"})

    def frames():
        while True:
            rgb = source.read()
            if rgb is None:
                return
            yield rgb

    try:
        rays, looked_at, missed = record_rays(frames(), estimator, targets, per_target, settle, show)
    finally:
        source.close()
        estimator.close()
        if monitor is not None:
            monitor.close()
    monitor_geometry = monitor_of(scenario)
    distinct = len({tuple(p) for p in looked_at})
    print(f"{len(rays)} rays on {distinct} of {len(targets)} targets ({missed} frames without a face)")
    if distinct < 1:
        print("error: no face was seen while the targets showed: nothing to fit", file=sys.stderr)
        return 1
    points = np.array([monitor_geometry.point_of_pixel(u, v, image_size) for u, v in looked_at])
    try:
        fit = fit_calibration(rays, points, scenario.user.head_position, monitor_geometry, image_size)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    path = fit.save(args.out)
    if fit.residual_deg > LARGE_RESIDUAL_DEG:
        print(f"warning: the residual is large (above {LARGE_RESIDUAL_DEG:g} degrees): the gaze estimate did not "
              "follow the targets; check that the face camera sees your eyes (light, glasses, distance) and "
              "calibrate again", file=sys.stderr)
    print(f"head position {tuple(round(x, 3) for x in fit.head_position)} m, gaze offset yaw "
          f"{fit.offset_yaw_deg:+.1f} deg, pitch {fit.offset_pitch_deg:+.1f} deg; residual {fit.residual_deg:.2f} deg, "
          f"{fit.residual_px or 0.0:.1f} px on the monitor's picture")
    print(f"wrote {path}: handover-drake live --calibration {path} ...")
    return 0
