"""A face video made from a real face photo (scikit-image's astronaut): the face turned about the
vertical, frame by frame, as a person turning to look at one side of the monitor."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from handover_drake.gaze_tracking import turned_face


def write_face_video(path, rgb: np.ndarray, yaw_deg: float, seconds: float = 5.0, fps: float = 30.0,
                     turn_s: float = 1.0) -> Path:
    """An MP4 of the face looking ahead, turning to `yaw_deg` over `turn_s`, then holding it."""
    path = Path(path)
    height, width = rgb.shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write {path}")
    for k in range(round(seconds * fps)):
        yaw = yaw_deg * min(1.0, k / (turn_s * fps))
        writer.write(cv2.cvtColor(turned_face(rgb, yaw), cv2.COLOR_RGB2BGR))
    writer.release()
    return path
