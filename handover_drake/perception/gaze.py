"""Gaze on the monitor: ray-plane intersection (Eq. 2-3), EMA (Eq. 4), Gaussian heatmap, metrics.

Pure numpy. Conventions (ARCHITECTURE.md): the monitor is the plane
``B_m + l V_m1 + m V_m2`` with ``B_m`` its bottom-left corner and ``V_m1``/``V_m2``
its full width and height vectors (metres, user frame); the scene image fills
the monitor, so the pixel of interest is ``(l W, (1 - m) H)`` with v pointing
down. Pixel (u, v) is column u, row v; a pixel's centre has integer coordinates.
Boxes are ``(u0, v0, u1, v1)`` half-open: columns u0..u1-1, rows v0..v1-1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

SIGMA_PX = 57.0          # paper: standard deviation of the heatmap on each axis
IOU_THRESHOLD = 0.01     # paper: heatmap values below 1% of the peak are dropped for IoU

Reason = Literal["ok", "invalid", "parallel", "behind", "off_screen"]


@dataclass(frozen=True)
class MonitorGeometry:
    """The monitor plane: bottom-left corner and full width/height vectors (m)."""

    bottom_left: np.ndarray
    width_vector: np.ndarray
    height_vector: np.ndarray

    @staticmethod
    def from_lists(bottom_left, width_vector, height_vector) -> "MonitorGeometry":
        return MonitorGeometry(np.asarray(bottom_left, float), np.asarray(width_vector, float),
                               np.asarray(height_vector, float))

    def point(self, l: float, m: float) -> np.ndarray:
        """B_p of Eq. 2: the point at fractions (l, m) of the width and height."""
        return self.bottom_left + l * self.width_vector + m * self.height_vector

    def point_of_pixel(self, u: float, v: float, image_size: tuple[int, int]) -> np.ndarray:
        """The monitor point showing pixel (u, v) of a W x H image."""
        width, height = image_size
        return self.point(u / width, 1.0 - v / height)


@dataclass(frozen=True)
class MonitorHit:
    """Where a gaze ray meets the monitor, or why it does not."""

    reason: Reason
    pixel: tuple[float, float] | None = None   # (u, v) when reason == "ok"
    fractions: tuple[float, float] | None = None   # (l, m), also for off-screen hits
    distance_m: float | None = None              # sigma of Eq. 3 (|V_u| = 1)

    @property
    def ok(self) -> bool:
        return self.reason == "ok"


def intersect_monitor(head_position, direction, monitor: MonitorGeometry,
                      image_size: tuple[int, int]) -> MonitorHit:
    """Solve B_m + l V_m1 + m V_m2 = B_u + s V_u for (l, m, s) (Eq. 2-3) and map to a pixel."""
    head = np.asarray(head_position, float)
    ray = np.asarray(direction, float)
    if head.shape != (3,) or ray.shape != (3,) or not (np.all(np.isfinite(head)) and np.all(np.isfinite(ray))):
        return MonitorHit("invalid")
    norm = np.linalg.norm(ray)
    if norm < 1e-12:
        return MonitorHit("invalid")
    ray = ray / norm
    system = np.column_stack([monitor.width_vector, monitor.height_vector, -ray])
    scale = np.linalg.norm(monitor.width_vector) * np.linalg.norm(monitor.height_vector)
    if abs(np.linalg.det(system)) < 1e-9 * scale:
        return MonitorHit("parallel")
    l, m, s = np.linalg.solve(system, head - monitor.bottom_left)
    if s <= 0.0:
        return MonitorHit("behind", fractions=(float(l), float(m)), distance_m=float(s))
    if not (0.0 <= l <= 1.0 and 0.0 <= m <= 1.0):
        return MonitorHit("off_screen", fractions=(float(l), float(m)), distance_m=float(s))
    width, height = image_size
    return MonitorHit("ok", (float(l * width), float((1.0 - m) * height)), (float(l), float(m)), float(s))


def ema_step(smoothed: np.ndarray | None, sample: np.ndarray, beta: float) -> np.ndarray:
    """Eq. 4: G'_{k+1} = beta G_{k+1} + (1 - beta) G'_k; the first sample starts the average."""
    sample = np.asarray(sample, float)
    if smoothed is None:
        return sample.copy()
    return beta * sample + (1.0 - beta) * np.asarray(smoothed, float)


def gaussian_heatmap(center: tuple[float, float] | None, image_size: tuple[int, int],
                     sigma_px: float = SIGMA_PX) -> np.ndarray:
    """(H, W) heatmap summing to 1: a Gaussian at `center` (sigma on each axis, no covariance).

    With no centre (no gaze estimate yet) the heatmap is flat.
    """
    width, height = image_size
    if center is None or not np.all(np.isfinite(center)):
        return np.full((height, width), 1.0 / (width * height))
    gu = np.exp(-0.5 * ((np.arange(width) - center[0]) / sigma_px) ** 2)
    gv = np.exp(-0.5 * ((np.arange(height) - center[1]) / sigma_px) ** 2)
    heatmap = np.outer(gv, gu)
    total = heatmap.sum()
    if total <= 0.0:          # centre far outside the image: nothing of the Gaussian lands on it
        return np.full((height, width), 1.0 / (width * height))
    return heatmap / total


def is_flat(heatmap: np.ndarray, tolerance: float = 1e-3) -> bool:
    """True when the heatmap carries no information (uniform within a relative tolerance)."""
    peak, low = float(heatmap.max()), float(heatmap.min())
    return peak <= 0.0 or (peak - low) <= tolerance * peak


@dataclass
class GazeSmoother:
    """The gaze core the GazeHeatmap system wraps: rays in, smoothed pixel and heatmap out.

    State vector: [u, v, has_estimate, last_sample_valid].
    """

    monitor: MonitorGeometry
    image_size: tuple[int, int]
    beta: float = 0.3
    sigma_px: float = SIGMA_PX

    def __post_init__(self) -> None:
        if not 0.0 < self.beta <= 1.0:
            raise ValueError(f"EMA beta must be in (0, 1], got {self.beta}")
        if self.sigma_px <= 0.0:
            raise ValueError(f"heatmap sigma must be positive, got {self.sigma_px}")

    @staticmethod
    def initial_state() -> np.ndarray:
        return np.array([np.nan, np.nan, 0.0, 0.0])

    def step(self, state: np.ndarray, head_position, direction) -> tuple[np.ndarray, MonitorHit]:
        """One gaze sample. A bad ray keeps the estimate and marks the sample invalid."""
        hit = intersect_monitor(head_position, direction, self.monitor, self.image_size)
        new = np.array(state, float)
        if not hit.ok:
            new[3] = 0.0
            return new, hit
        previous = new[:2] if new[2] > 0.5 else None
        new[:2] = ema_step(previous, np.array(hit.pixel), self.beta)
        new[2], new[3] = 1.0, 1.0
        return new, hit

    @staticmethod
    def pixel(state: np.ndarray) -> np.ndarray:
        return np.array(state[:2], float) if state[2] > 0.5 else np.array([np.nan, np.nan])

    def heatmap(self, state: np.ndarray) -> np.ndarray:
        center = tuple(state[:2]) if state[2] > 0.5 else None
        return gaussian_heatmap(center, self.image_size, self.sigma_px)

    def empty_heatmap(self) -> np.ndarray:
        return gaussian_heatmap(None, self.image_size, self.sigma_px)


# ---------------------------------------------------------------- metrics (paper, Table 1)


def box_mask(box: tuple[int, int, int, int], shape: tuple[int, int]) -> np.ndarray:
    mask = np.zeros(shape, bool)
    u0, v0, u1, v1 = (int(round(x)) for x in box)
    mask[max(v0, 0):max(v1, 0), max(u0, 0):max(u1, 0)] = True
    return mask


def mass_in_box(heatmap: np.ndarray, box: tuple[int, int, int, int]) -> float:
    """Heatmap mass inside a box: the object score of Algorithm 1 (line 2)."""
    u0, v0, u1, v1 = (int(round(x)) for x in box)
    return float(heatmap[max(v0, 0):max(v1, 0), max(u0, 0):max(u1, 0)].sum())


def heatmap_iou(heatmap: np.ndarray, box: tuple[int, int, int, int], threshold: float = IOU_THRESHOLD) -> float:
    """The paper's heatmap IoU: kept heatmap inside the box over the area of (box union kept heatmap).

    The heatmap is taken relative to its peak (values in [0, 1]) and values below
    `threshold` are dropped. Relative to the peak, not the normalised mass: a mass
    that sums to 1 over an area of thousands of pixels would give ratios near 1e-4,
    not the paper's 35-40%.
    """
    peak = float(heatmap.max())
    if peak <= 0.0:
        return 0.0
    relative = heatmap / peak
    kept = relative >= threshold
    inside = box_mask(box, heatmap.shape)
    union = np.count_nonzero(inside | kept)
    return float(relative[inside & kept].sum() / union) if union else 0.0


def chosen_by_gaze(heatmap: np.ndarray, boxes: list[tuple[int, int, int, int]]) -> int:
    """Index of the box with the most heatmap mass (the paper's SR decision)."""
    return int(np.argmax([mass_in_box(heatmap, box) for box in boxes]))


def miss_distance_px(pixel, box: tuple[int, int, int, int]) -> float:
    """Pixel distance from the gaze point to the box; 0 when the point is inside."""
    u, v = float(pixel[0]), float(pixel[1])
    u0, v0, u1, v1 = box
    du = max(u0 - u, 0.0, u - (u1 - 1))
    dv = max(v0 - v, 0.0, v - (v1 - 1))
    return float(np.hypot(du, dv))
