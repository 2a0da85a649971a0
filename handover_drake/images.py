"""Turning Drake camera images into files people can look at."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

EMPTY_LABEL = 32766  # drake RenderLabel::kEmpty


def rgb_array(image) -> np.ndarray:
    """(H, W, 3) uint8 RGB from a Drake ImageRgba8U."""
    return np.array(image.data[:, :, :3], dtype=np.uint8)


def depth_array(image) -> np.ndarray:
    """(H, W) float32 metres from a Drake ImageDepth32F; holes and out-of-range are inf/0."""
    return np.array(image.data[:, :, 0], dtype=np.float32)


def label_array(image) -> np.ndarray:
    return np.array(image.data[:, :, 0], dtype=np.int32)


def save_rgb(path: Path, rgb: np.ndarray) -> None:
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def save_depth(path_mm: Path, path_preview: Path, depth_m: np.ndarray) -> None:
    """16-bit PNG in millimetres (0 = no reading) and a colour preview."""
    valid = np.isfinite(depth_m) & (depth_m > 0)
    millimetres = np.where(valid, np.clip(depth_m * 1000.0, 0, 65535), 0).astype(np.uint16)
    cv2.imwrite(str(path_mm), millimetres)
    preview = np.zeros(depth_m.shape, np.uint8)
    if valid.any():
        lo, hi = np.percentile(depth_m[valid], [1, 99])
        preview[valid] = (255 * (1 - np.clip((depth_m[valid] - lo) / max(hi - lo, 1e-6), 0, 1))).astype(np.uint8)
    coloured = cv2.applyColorMap(preview, cv2.COLORMAP_TURBO)
    coloured[~valid] = 0
    cv2.imwrite(str(path_preview), coloured)


def label_colours(labels: np.ndarray) -> np.ndarray:
    """A distinct colour per label value (empty pixels black), (H, W, 3) RGB uint8."""
    out = np.zeros(labels.shape + (3,), np.uint8)
    for value in np.unique(labels):
        if value == EMPTY_LABEL:
            continue
        hue = (int(value) * 47) % 180
        colour = cv2.cvtColor(np.uint8([[[hue, 200, 230]]]), cv2.COLOR_HSV2RGB)[0, 0]
        out[labels == value] = colour
    return out
