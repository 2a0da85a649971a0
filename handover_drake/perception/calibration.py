"""Gaze calibration: what the paper takes as known, fitted from a person looking at targets on the monitor.

The paper measures the head position B_u and treats the gaze ensemble V_u as unbiased. A real person's
estimate is off by a few degrees (where the eyes sit behind the landmarks, the iris model's gains, the
face camera's mounting), so `fit_calibration` fits the head position and a small rotation of the gaze
ray in the monitor frame U (x right, y from the head toward the monitor, z up) to rays recorded while the
person looked at known points: `GazeCalibration.apply(v)` is the ray the heatmap should use. One target
fits the rotation alone (the head kept where it was); three or more fit the head too. Written and read as
YAML (`save`, `load`), which `live --calibration FILE` reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handover_drake.perception.gaze import MonitorGeometry, intersect_monitor

HEAD_RANGE_M = 0.2          # how far a fit may move the head from where it was measured, per axis


def offset_rotation(yaw_deg: float, pitch_deg: float) -> np.ndarray:
    """Yaw about U's z (to the left positive), then pitch about U's x (up positive)."""
    a, b = np.radians(yaw_deg), np.radians(pitch_deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(b), -np.sin(b)], [0.0, np.sin(b), np.cos(b)]])
    return Rz @ Rx


@dataclass(frozen=True)
class GazeCalibration:
    head_position: tuple[float, float, float]
    offset_yaw_deg: float = 0.0
    offset_pitch_deg: float = 0.0
    residual_deg: float | None = None        # RMS angle between the corrected rays and the targets
    residual_px: float | None = None         # RMS distance on the monitor image, pixels
    targets: int = 0

    @property
    def rotation(self) -> np.ndarray:
        return offset_rotation(self.offset_yaw_deg, self.offset_pitch_deg)

    def apply(self, direction: np.ndarray) -> np.ndarray:
        return self.rotation @ np.asarray(direction, float)

    def save(self, path: str | Path) -> Path:
        import yaml

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fields = {"head_position": [round(float(x), 5) for x in self.head_position],
                  "offset_yaw_deg": round(float(self.offset_yaw_deg), 4),
                  "offset_pitch_deg": round(float(self.offset_pitch_deg), 4),
                  "residual_deg": None if self.residual_deg is None else round(float(self.residual_deg), 3),
                  "residual_px": None if self.residual_px is None else round(float(self.residual_px), 2),
                  "targets": int(self.targets)}
        path.write_text("# handover_drake gaze calibration (handover-drake calibrate); monitor frame U, metres\n"
                        + yaml.safe_dump(fields, sort_keys=False))
        return path

    @staticmethod
    def load(path: str | Path) -> GazeCalibration:
        import yaml

        path = Path(path)
        try:
            fields = yaml.safe_load(path.read_text()) or {}
        except (OSError, yaml.YAMLError) as error:
            raise ValueError(f"cannot read the gaze calibration {path}: {error}") from error
        head = fields.get("head_position")
        if not (isinstance(head, list) and len(head) == 3 and all(isinstance(x, (int, float)) for x in head)):
            raise ValueError(f"{path}: head_position must be three numbers (metres, monitor frame), got {head!r}")
        yaw, pitch = fields.get("offset_yaw_deg", 0.0), fields.get("offset_pitch_deg", 0.0)
        for name, value in (("offset_yaw_deg", yaw), ("offset_pitch_deg", pitch)):
            if not isinstance(value, (int, float)) or abs(value) > 45.0:
                raise ValueError(f"{path}: {name} must be a number of degrees within 45, got {value!r}")
        return GazeCalibration(tuple(float(x) for x in head), float(yaw), float(pitch), fields.get("residual_deg"),
                               fields.get("residual_px"), int(fields.get("targets") or 0))


def _angles(directions: np.ndarray, targets: np.ndarray, head: np.ndarray, yaw: float, pitch: float) -> np.ndarray:
    rays = directions @ offset_rotation(yaw, pitch).T
    wanted = targets - head
    wanted /= np.linalg.norm(wanted, axis=1, keepdims=True)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(rays * wanted, axis=1), -1.0, 1.0)))


def fit_calibration(directions, targets_U, head_guess, monitor: MonitorGeometry | None = None,
                    image_size: tuple[int, int] | None = None, fit_head: bool | None = None) -> GazeCalibration:
    """The head position and gaze rotation that best turn the recorded `directions` (N x 3, monitor frame;
    several per target allowed) toward `targets_U` (N x 3, the points looked at). `fit_head` (default: with
    three distinct targets or more) also moves the head from `head_guess`. The residual is in degrees and,
    given the monitor, in pixels of the monitor image."""
    from scipy.optimize import least_squares

    directions = np.asarray(directions, float).reshape(-1, 3)
    targets = np.asarray(targets_U, float).reshape(-1, 3)
    head0 = np.asarray(head_guess, float)
    if len(directions) != len(targets) or not len(directions):
        raise ValueError(f"calibration needs one target per ray: {len(directions)} rays, {len(targets)} targets")
    if not (np.all(np.isfinite(directions)) and np.all(np.isfinite(targets))):
        raise ValueError("calibration rays and targets must be finite (drop the frames with no face)")
    distinct = len(np.unique(np.round(targets, 4), axis=0))
    fit_head = distinct >= 3 if fit_head is None else fit_head
    if fit_head and distinct < 3:
        raise ValueError(f"fitting the head position needs three targets or more, got {distinct}")

    def residual(x):
        head = x[2:] if fit_head else head0
        err = np.radians(_angles(directions, targets, head, x[0], x[1]))
        # The head stays near where it was measured: a weak prior (10 cm off weighs as a 0.01 degree miss), for
        # the directions the targets leave free. A sideways head and a yaw trade nearly one for the other
        # (targets within 20 cm of the centre, 60 cm away): the gaze points they predict agree either way.
        return np.concatenate([err, (head - head0) / 0.1 * np.radians(0.01)]) if fit_head else err

    x0 = np.concatenate([[0.0, 0.0], head0]) if fit_head else np.zeros(2)
    # The head within HEAD_RANGE_M of where it was measured, the offset within 45 degrees: rays that barely
    # move (a gaze estimate that under-reads the eyes) would otherwise send the head metres away, where
    # every target lies in about one direction.
    low = np.concatenate([[-45.0, -45.0], head0 - HEAD_RANGE_M])[:len(x0)]
    high = np.concatenate([[45.0, 45.0], head0 + HEAD_RANGE_M])[:len(x0)]
    fit = least_squares(residual, x0, x_scale=np.concatenate([[5.0, 5.0], [0.05] * 3])[:len(x0)], bounds=(low, high),
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    yaw, pitch = float(fit.x[0]), float(fit.x[1])
    head = fit.x[2:] if fit_head else head0
    angles = _angles(directions, targets, head, yaw, pitch)
    residual_px = None
    if monitor is not None and image_size is not None:
        errors = []
        for v, target in zip(directions @ offset_rotation(yaw, pitch).T, targets):
            hit = intersect_monitor(head, v, monitor, image_size)
            want = intersect_monitor(head, target - head, monitor, image_size)
            if hit.fractions is not None and want.fractions is not None:
                delta = (np.array(hit.fractions) - np.array(want.fractions)) * np.array(image_size)
                errors.append(float(np.hypot(*delta)))
        residual_px = float(np.sqrt(np.mean(np.square(errors)))) if errors else None
    return GazeCalibration(tuple(float(h) for h in head), yaw, pitch, float(np.sqrt(np.mean(angles ** 2))),
                           residual_px, distinct)


def target_pixels(count: int, image_size: tuple[int, int], margin: float = 0.1) -> list[tuple[float, float]]:
    """`count` calibration targets (5: the centre and four corners; 9: a 3 x 3 grid) as pixels of the
    monitor's picture, `margin` of its size in from the edges."""
    width, height = image_size
    lo, hi = margin, 1.0 - margin
    if count == 5:
        fractions = [(0.5, 0.5), (lo, lo), (hi, lo), (lo, hi), (hi, hi)]
    elif count == 9:
        fractions = [(0.5, 0.5)] + [(l, m) for m in (lo, 0.5, hi) for l in (lo, 0.5, hi) if (l, m) != (0.5, 0.5)]
    else:
        raise ValueError(f"calibration takes 5 or 9 targets, not {count}")
    return [(l * width, m * height) for l, m in fractions]


def record_rays(frames, estimator, targets_px: list[tuple[float, float]], frames_per_target: int,
                settle_frames: int, on_target=None) -> tuple[list, list, int]:
    """Rays from a stream of face frames while the person looks at each target in turn: the first
    `settle_frames` of a target's `frames_per_target` are skipped (the eyes move there), the rest kept
    where a face is found. ``on_target(k, pixel)`` is called as each target starts (to show it). Returns
    (rays, the target pixel of each ray, frames with no face)."""
    rays, looked_at, missed = [], [], 0
    frames = iter(frames)
    for k, pixel in enumerate(targets_px):
        if on_target is not None:
            on_target(k, pixel)
        for j in range(frames_per_target):
            rgb = next(frames, None)
            if rgb is None:
                return rays, looked_at, missed
            if j < settle_frames:
                continue
            estimate = estimator.estimate(rgb)
            if estimate.face_found:
                rays.append(estimate.gaze_direction)
                looked_at.append(pixel)
            else:
                missed += 1
    return rays, looked_at, missed
