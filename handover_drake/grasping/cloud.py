"""The selected object's point cloud: masked depth to points, outliers out, normals, completion.

Algorithm 2, lines 1-4: points of the mask in W, statistical outlier removal
(Open3D), a voxel grid, normals oriented toward the camera; then the unseen back
completed (the paper uses PoinTr). The default, for the wrist camera's view from
above, extrudes the walls under the object's outline down to the table
(`complete_by_extrusion`). An optional torch completion network takes the
normalised partial cloud and returns points.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handover_drake.perception.segmentation import TablePlane

VOXEL_M = 0.003


@dataclass(frozen=True)
class ObjectCloud:
    """Points (W) with outward normals; `observed` marks camera points (False: completed)."""

    points: np.ndarray
    normals: np.ndarray
    observed: np.ndarray


def clean_cloud(points: np.ndarray, camera_W: np.ndarray, voxel_m: float = VOXEL_M) -> tuple[np.ndarray, np.ndarray]:
    """Outliers removed, voxel-downsampled, normals estimated and turned toward the camera."""
    import open3d as o3d

    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < 10:
        return points, np.zeros_like(points)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    cloud = cloud.voxel_down_sample(voxel_m)
    if len(cloud.points) >= 20:
        cloud, _ = cloud.remove_statistical_outlier(nb_neighbors=16, std_ratio=2.0)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * voxel_m, max_nn=24))
    cloud.orient_normals_towards_camera_location(camera_W)
    return np.asarray(cloud.points), np.asarray(cloud.normals)


def masked_points(points_W: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The (H, W, 3) point image's valid points under a mask."""
    selected = points_W[mask]
    return selected[np.all(np.isfinite(selected), axis=1)]


def complete_by_extrusion(points: np.ndarray, normals: np.ndarray, table: TablePlane, cell_m: float = 0.003,
                          step_m: float = 0.003) -> ObjectCloud:
    """Walls under the silhouette, extruded down to the table (a 2.5D completion).

    Seen from above, an object shows its top; the sides under its outline are
    hidden. Each outline cell of the footprint gets a column of points from the
    table up to the height seen there, with the outline's outward normal.
    """
    import cv2

    up = table.normal
    e1, e2 = table.basis()
    xy = table.flatten(points)
    heights = table.height(points)
    lo = xy.min(axis=0) - 2 * cell_m
    cells = np.floor((xy - lo) / cell_m).astype(int)
    shape = tuple(cells.max(axis=0)[::-1] + 3)
    top = np.full(shape, -np.inf)
    np.maximum.at(top, (cells[:, 1], cells[:, 0]), heights)
    occupied = np.isfinite(top).astype(np.uint8)
    occupied = cv2.morphologyEx(occupied, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    # Heights of cells filled by the closing: the highest neighbour's.
    filled = cv2.dilate(np.where(np.isfinite(top), top, 0.0).astype(np.float32), np.ones((3, 3), np.uint8))
    top = np.where(np.isfinite(top), top, filled)
    contours, _ = cv2.findContours(occupied, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return ObjectCloud(points, normals, np.ones(len(points), bool))
    distance = cv2.distanceTransform(occupied, cv2.DIST_L2, 3)
    gy, gx = np.gradient(cv2.GaussianBlur(distance, (5, 5), 0))
    walls, wall_normals = [], []
    for contour in contours:
        for col, row in contour[:, 0, :]:
            outward = -np.array([gx[row, col], gy[row, col]])
            if np.linalg.norm(outward) < 1e-6 or top[row, col] <= 0:
                continue
            outward /= np.linalg.norm(outward)
            centre_xy = lo + (np.array([col, row]) + 0.5) * cell_m
            for h in np.arange(0.002, top[row, col], step_m):
                walls.append(centre_xy[0] * e1 + centre_xy[1] * e2 + (h - table.offset) * up)
                wall_normals.append(outward[0] * e1 + outward[1] * e2)
    if not walls:
        return ObjectCloud(points, normals, np.ones(len(points), bool))
    walls, wall_normals = np.array(walls), np.array(wall_normals)
    return ObjectCloud(np.vstack([points, walls]), np.vstack([normals, wall_normals]),
                       np.concatenate([np.ones(len(points), bool), np.zeros(len(walls), bool)]))


class TorchCompletionBackend:
    """Point cloud completion by a torch network (PoinTr-like) whose weights come from a path.

    The module maps a (1, N, 3) partial cloud, centred and scaled to unit radius,
    to a (1, M, 3) complete one in the same normalised frame. Give a state dict and
    the `model` it belongs to, or an exported program (``.pt2``).
    """

    def __init__(self, weights: str | Path, model=None, points_in: int = 1024):
        import torch
        path = Path(weights)
        if not path.is_file():
            raise FileNotFoundError(f"completion network weights not found: {path}")
        if model is None:
            model = torch.export.load(str(path)).module()
        else:
            model.load_state_dict(torch.load(str(path), map_location="cpu", weights_only=True))
            model.eval()
        self._torch, self._model, self._n = torch, model, points_in

    def __call__(self, points: np.ndarray, normals: np.ndarray, camera_W: np.ndarray) -> ObjectCloud:
        rng = np.random.default_rng(0)
        chosen = points[rng.choice(len(points), self._n, replace=len(points) < self._n)]
        centre = chosen.mean(axis=0)
        scale = max(float(np.linalg.norm(chosen - centre, axis=1).max()), 1e-6)
        tensor = self._torch.from_numpy(((chosen - centre) / scale).astype(np.float32))[None]
        with self._torch.no_grad():
            completed = self._model(tensor)[0].numpy().astype(float) * scale + centre
        all_points = np.vstack([points, completed])
        return ObjectCloud(all_points, _normals_for(all_points, points, normals, completed),
                           np.concatenate([np.ones(len(points), bool), np.zeros(len(completed), bool)]))


def _normals_for(all_points, points, normals, completed) -> np.ndarray:
    """Normals for observed points as estimated; completed points point away from the cloud's centre."""
    centre = all_points.mean(axis=0)
    outward = completed - centre
    outward /= np.maximum(np.linalg.norm(outward, axis=1, keepdims=True), 1e-9)
    return np.vstack([normals, outward])
