"""Gaze from a real face camera or a video file: a track on the monitor and a heatmap overlay.

Frame by frame: the face gaze estimator (MediaPipe head direction + iris eye
model, or a torch gaze network) gives V_u in the monitor frame, `GazeSmoother`
intersects it with the monitor (Eq. 2-3), smooths (Eq. 4) and draws the heatmap.
Used by the CLI verb `gaze`.
"""

from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from handover_drake.perception.face_gaze import GazeEstimatorCore
from handover_drake.perception.gaze import GazeSmoother


@dataclass(frozen=True)
class TrackRow:
    """One frame of the gaze track."""

    frame: int
    time_s: float
    face_found: bool
    reason: str                # "ok", "no_face", or why the ray missed the screen
    raw_u: float | None
    raw_v: float | None
    u: float | None            # smoothed pixel of interest
    v: float | None
    estimator_ms: float


def video_frames(source: str | int, max_frames: int | None = None) -> Iterator[tuple[float, np.ndarray]]:
    """(time s, RGB frame) from a video file or a camera index."""
    capture = cv2.VideoCapture(source)
    if not capture.isOpened():
        raise FileNotFoundError(f"cannot open video source {source!r}")
    fps = capture.get(cv2.CAP_PROP_FPS) or 30.0
    k = 0
    try:
        while max_frames is None or k < max_frames:
            ok, bgr = capture.read()
            if not ok:
                break
            yield k / fps, cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            k += 1
    finally:
        capture.release()


def turned_face(rgb: np.ndarray, yaw_deg: float) -> np.ndarray:
    """A face photo as a plane turned `yaw_deg` about its vertical centre line, seen by a pinhole camera of
    focal length the image width (positive: the face turns to its left, the viewer's right): a synthetic
    face video for tests and benchmarks."""
    height, width = rgb.shape[:2]
    K = np.array([[width, 0.0, width / 2], [0.0, width, height / 2], [0.0, 0.0, 1.0]])
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    return cv2.warpPerspective(rgb, K @ R @ np.linalg.inv(K), (width, height), borderMode=cv2.BORDER_REPLICATE)


def track(frames: Iterator[tuple[float, np.ndarray]], estimator: GazeEstimatorCore,
          smoother: GazeSmoother, on_frame=None) -> tuple[list[TrackRow], np.ndarray]:
    """Run estimator and smoother over the frames; the track and the final smoother state.

    ``on_frame(k, state)`` is called after each frame (e.g. to write an overlay video).
    """
    state = smoother.initial_state()
    rows = []
    for k, (t, rgb) in enumerate(frames):
        start = time.perf_counter()
        estimate = estimator.estimate(rgb)
        elapsed_ms = 1000 * (time.perf_counter() - start)
        raw = (None, None)
        if estimate.face_found:
            state, hit = smoother.step(state, estimate.head_position, estimate.gaze_direction)
            reason = hit.reason
            if hit.ok:
                raw = hit.pixel
        else:
            reason = "no_face"
        pixel = smoother.pixel(state)
        smoothed = (None, None) if not np.all(np.isfinite(pixel)) else (float(pixel[0]), float(pixel[1]))
        rows.append(TrackRow(k, round(t, 4), estimate.face_found, reason, *raw, *smoothed, round(elapsed_ms, 2)))
        if on_frame is not None:
            on_frame(k, state)
    return rows, state


def make_estimator(scenario, eye_backend=None, model_path=None, calibration=None) -> GazeEstimatorCore:
    """The scenario's face gaze estimator: MediaPipe tracker, face camera pose, head calibration, alpha;
    a person's `calibration.GazeCalibration` (head position and gaze offset) in place of the scenario's head."""
    from handover_drake.perception.face_gaze import MediaPipeFaceTracker, look_at_rotation

    head = np.asarray(scenario.user.head_position if calibration is None else calibration.head_position, float)
    R_UF = look_at_rotation(np.asarray(scenario.gaze.face_camera_xyz, float), head)
    return GazeEstimatorCore(MediaPipeFaceTracker(model_path), R_UF, head, scenario.gaze.alpha, eye_backend,
                             None if calibration is None else calibration.rotation)


def make_smoother(scenario) -> GazeSmoother:
    from handover_drake.perception.gaze import MonitorGeometry

    m = scenario.monitor
    return GazeSmoother(MonitorGeometry.from_lists(m.bottom_left, m.width_vector, m.height_vector),
                        (scenario.camera.width, scenario.camera.height), scenario.gaze.beta, scenario.gaze.sigma_px)


def overlay(scene_rgb: np.ndarray, heatmap: np.ndarray, pixel=None) -> np.ndarray:
    """The heatmap over the scene image (RGB uint8), the gaze point as a cross."""
    relative = (255 * heatmap / max(float(heatmap.max()), 1e-12)).astype(np.uint8)
    colour = cv2.cvtColor(cv2.applyColorMap(relative, cv2.COLORMAP_INFERNO), cv2.COLOR_BGR2RGB)
    weight = (relative.astype(np.float32) / 255.0)[..., None] * 0.6
    out = (scene_rgb.astype(np.float32) * (1 - weight) + colour.astype(np.float32) * weight).astype(np.uint8)
    if pixel is not None and np.all(np.isfinite(pixel)):
        cv2.drawMarker(out, (int(round(pixel[0])), int(round(pixel[1]))), (0, 255, 255), cv2.MARKER_CROSS, 24, 2)
    return out


def write_track(out: Path, rows: list[TrackRow]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    fields = list(TrackRow.__dataclass_fields__)
    with open(out / "gaze_track.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(fields)
        for row in rows:
            writer.writerow([getattr(row, f) for f in fields])
    (out / "gaze_track.json").write_text(json.dumps([row.__dict__ for row in rows], indent=1))
