"""Turning Drake camera images into files people can look at."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

EMPTY_LABEL = 32766  # drake RenderLabel::kEmpty
FEW_POINTS = 16     # up to this many dots drawn as circles, one at a time
JPEG_QUALITY = 80   # the monitor page's pictures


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


def jpeg(picture: np.ndarray) -> bytes | None:
    """An RGB picture as the monitor page's JPEG (None if OpenCV could not encode it)."""
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    return data.tobytes() if ok else None


def heat_level(heatmap: np.ndarray | None) -> np.ndarray | None:
    """A heatmap as `summary_image` colours it: 0-255 of its maximum, uint8 (the same colours from a quarter of
    a float picture's bytes)."""
    if heatmap is None or heatmap.max() <= 0:
        return heatmap
    return cv2.convertScaleAbs(heatmap, alpha=255.0 / float(heatmap.max()))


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


def _draw_points(image: np.ndarray, pixels: np.ndarray, colour, radius: int = 2) -> None:
    """Filled dots of `radius` px at `pixels` (N, 2) inside the image. A few as anti-aliased circles; many (a
    hand's or the gripper's cloud, thousands) at once, each the pixels of a disc around it (0.2 ms for 4,000,
    where a circle each took 20)."""
    uv = np.round(np.asarray(pixels, float).reshape(-1, 2))
    uv = uv[np.all(np.isfinite(uv), axis=1)].astype(int)
    height, width = image.shape[:2]
    uv = uv[(uv[:, 0] >= 0) & (uv[:, 0] < width) & (uv[:, 1] >= 0) & (uv[:, 1] < height)]
    if len(uv) <= FEW_POINTS:
        for u, v in uv:
            cv2.circle(image, (int(u), int(v)), radius, colour, -1, cv2.LINE_AA)
        return
    du, dv = np.mgrid[-radius:radius + 1, -radius:radius + 1].reshape(2, -1)
    disc = du ** 2 + dv ** 2 <= radius ** 2 + radius           # radius 1: a 3 x 3 square, as LINE_AA's blob
    u = (uv[:, :1] + du[disc]).ravel()
    v = (uv[:, 1:] + dv[disc]).ravel()
    keep = (u >= 0) & (u < width) & (v >= 0) & (v < height)
    image[v[keep], u[keep]] = colour


def project(points_W: np.ndarray, X_WC: np.ndarray, K) -> np.ndarray:
    """Pixels (u, v) of points in W seen by the camera at X_WC with intrinsics K (fx, fy, cx, cy)."""
    p_C = (points_W - X_WC[:3, 3]) @ X_WC[:3, :3]
    return np.column_stack([K.fx * p_C[:, 0] / p_C[:, 2] + K.cx, K.fy * p_C[:, 1] / p_C[:, 2] + K.cy])


def summary_image(rgb: np.ndarray, heatmap: np.ndarray | None, selection, grasp, X_WC: np.ndarray, K,
                  caption: list[str], gaze_pixel=None) -> np.ndarray:
    """The monitor view: the gaze heatmap (and its point, a cross), the candidate and chosen boxes, the
    part region, the chosen grasp and the predicted hands, a caption below."""
    from handover_drake.grasping.cograsp import gripper_points, hand_points
    from handover_drake.grasping.planner import hold_points

    image = rgb[:, :, :3].copy()
    if heatmap is not None and heatmap.shape == image.shape[:2] and heatmap.max() > 0:
        # In OpenCV throughout (scaling, colour map, per-pixel blend): 2 ms a picture, numpy's took 16.
        level = heat_level(heatmap)
        heat = cv2.cvtColor(cv2.applyColorMap(level, cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)
        weight = cv2.multiply(level, 0.55 / 255.0, dtype=cv2.CV_32F)
        image = cv2.blendLinear(image, heat, 1.0 - weight, weight)
    if selection is not None:
        for candidate in selection.candidates:
            u0, v0, u1, v1 = candidate.box
            cv2.rectangle(image, (u0, v0), (u1 - 1, v1 - 1), (255, 255, 255), 1)
        if selection.object_box is not None:
            u0, v0, u1, v1 = selection.object_box
            cv2.rectangle(image, (u0, v0), (u1 - 1, v1 - 1), (40, 220, 40), 2)
        if selection.part_mask is not None and selection.part_mask.any():
            contours, _ = cv2.findContours(selection.part_mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                           cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(image, contours, -1, (0, 230, 230), 2)
    if grasp is not None and grasp.ok and grasp.grasp is not None:
        for hand in grasp.hands:
            _draw_points(image, project(hand_points(hand), X_WC, K), (255, 150, 40), 1)
        g = grasp.grasp
        _draw_points(image, project(gripper_points(g.X_WG, g.width_m), X_WC, K), (230, 40, 40), 1)
        contacts = project(hold_points([g])[0][:2], X_WC, K)
        _draw_points(image, contacts, (255, 255, 0), 4)
        a, b = np.round(contacts).astype(int)
        cv2.line(image, tuple(int(x) for x in a), tuple(int(x) for x in b), (255, 255, 0), 1, cv2.LINE_AA)
    if gaze_pixel is not None and np.all(np.isfinite(gaze_pixel)):
        cv2.drawMarker(image, (round(float(gaze_pixel[0])), round(float(gaze_pixel[1]))), (255, 255, 255),
                       cv2.MARKER_CROSS, 22, 2)
    banner = np.full((22 * len(caption) + 8, image.shape[1], 3), 30, np.uint8)
    for k, line in enumerate(caption):
        cv2.putText(banner, line, (8, 20 + 22 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (235, 235, 235), 1, cv2.LINE_AA)
    return np.vstack([image, banner])
