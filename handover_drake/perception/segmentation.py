"""Class-agnostic object instances from one RGB-D frame.

1. Depth to points in W with the camera intrinsics and X_WC.
2. The table plane by RANSAC (Open3D); object points are those 4 mm - 0.4 m above it.
3. Points clustered into instances over the pixel grid: neighbouring pixels join when their 3D points
   are within `join_m` (a Euclidean clustering of the organised cloud; the walls of a mug connect
   its rim to its bottom).
4. Touching objects come apart along colour edges: a cluster is cut along strong colour edges and
   two large pieces stay apart when the boundary between them is short compared with their widths
   (two cans touching along a line); a boundary as wide as the pieces (a knife's handle and blade,
   a bottle and its cap) is one object with two colours, and merges back.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from handover_drake.messages import shared_when_copied

TABLE_DISTANCE_M = 0.002     # simulated depth is exact; a real D435 wants about 4 mm
MIN_HEIGHT_M = 0.002
MAX_HEIGHT_M = 0.4
MIN_INSTANCE_PX = 120


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @staticmethod
    def centred(width: int, height: int, fx: float, fy: float) -> "CameraIntrinsics":
        return CameraIntrinsics(width, height, fx, fy, (width - 1) / 2.0, (height - 1) / 2.0)


@dataclass(frozen=True)
class TablePlane:
    normal: np.ndarray     # unit, pointing up (toward the camera)
    offset: float          # plane: normal . p + offset = 0

    def height(self, points: np.ndarray) -> np.ndarray:
        return points @ self.normal + self.offset

    def basis(self) -> tuple[np.ndarray, np.ndarray]:
        """Two unit vectors spanning the plane (e1 x e2 = normal)."""
        helper = np.array([1.0, 0.0, 0.0]) if abs(self.normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = np.cross(self.normal, helper)
        e1 /= np.linalg.norm(e1)
        return e1, np.cross(self.normal, e1)

    def flatten(self, points: np.ndarray) -> np.ndarray:
        """(N, 2) coordinates of points in the plane's basis."""
        e1, e2 = self.basis()
        return np.column_stack([points @ e1, points @ e2])


@dataclass(frozen=True)
class Instance:
    """One segmented object: its pixels and 3D points (W)."""

    index: int
    mask: np.ndarray                   # (H, W) bool
    box: tuple[int, int, int, int]     # (u0, v0, u1, v1) half-open
    points_W: np.ndarray               # (N, 3) of the mask's valid pixels
    heights: np.ndarray                # (N,) above the table
    rgb: np.ndarray                    # (N, 3) uint8 colours of those pixels

    @property
    def area_px(self) -> int:
        return int(self.mask.sum())


@shared_when_copied
@dataclass(frozen=True)
class Segmentation:
    instances: list[Instance]
    table: TablePlane | None
    points_W: np.ndarray      # (H, W, 3), NaN where depth is invalid
    foreground: np.ndarray    # (H, W) bool
    reason: str = ""
    image: np.ndarray | None = None   # the RGB frame, for detectors that look at pixels
    X_WC: np.ndarray | None = None    # the camera's pose the frame was seen from (4 x 4)


NO_SEGMENTATION = Segmentation([], None, np.zeros((0, 0, 3)), np.zeros((0, 0), bool), reason="no frame looked at yet")


def depth_to_points(depth_m: np.ndarray, K: CameraIntrinsics, X_WC: np.ndarray) -> np.ndarray:
    """(H, W, 3) points in W (NaN where the depth is missing, zero or infinite)."""
    height, width = depth_m.shape
    u, v = np.meshgrid(np.arange(width), np.arange(height))
    z = np.where(np.isfinite(depth_m) & (depth_m > 0), depth_m, np.nan).astype(np.float64)
    p_C = np.stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z], axis=-1)
    R, t = X_WC[:3, :3], X_WC[:3, 3]
    return p_C @ R.T + t


def fit_table_plane(points: np.ndarray, camera_position: np.ndarray, seed: int = 0,
                    max_points: int = 20000) -> TablePlane | None:
    """The dominant plane (RANSAC, Open3D), refined by least squares on its inliers; normal turned
    toward the camera.

    Open3D's RANSAC runs its iterations on several threads, so with the same seed and points its
    plane still varies a little from run to run (1e-5 rad, 2 um: enough to change a grasp plan and
    an episode's outcome). Two least-squares refits on the points within the inlier distance
    (one pass at twice it) land on the same inlier set and so on the same plane, bit for bit.
    """
    import open3d as o3d

    valid = points[np.all(np.isfinite(points), axis=1)]
    if len(valid) < 100:
        return None
    rng = np.random.default_rng(seed)
    if len(valid) > max_points:
        valid = valid[rng.choice(len(valid), max_points, replace=False)]
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(valid))
    o3d.utility.random.seed(seed)
    (a, b, c, d), inliers = cloud.segment_plane(TABLE_DISTANCE_M, 3, 300)
    if len(inliers) < 0.2 * len(valid):
        return None
    normal = np.array([a, b, c])
    scale = np.linalg.norm(normal)
    normal, d = normal / scale, d / scale
    for distance in (2 * TABLE_DISTANCE_M, TABLE_DISTANCE_M):
        near = valid[np.abs(valid @ normal + d) <= distance]
        if len(near) < 3:
            break
        normal, d = least_squares_plane(near)
    if normal @ camera_position + d < 0:
        normal, d = -normal, -d
    return TablePlane(normal, float(d))


def least_squares_plane(points: np.ndarray) -> tuple[np.ndarray, float]:
    """(unit normal, offset) of the plane n.p + d = 0 nearest the points in the least-squares sense.

    The scatter matrix is summed by numpy's own loops (einsum), not a threaded BLAS: the same points
    give the same plane every run.
    """
    centre = points.mean(axis=0)
    offsets = points - centre
    scatter = np.einsum("ni,nj->ij", offsets, offsets)
    _, vectors = np.linalg.eigh(scatter)
    normal = vectors[:, 0]
    return normal, float(-normal @ centre)


def _grid_components(valid: np.ndarray, points: np.ndarray, join_m: float) -> np.ndarray:
    """Label image of pixel-grid components whose neighbouring 3D points are within join_m."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    height, width = valid.shape
    index = np.arange(height * width).reshape(height, width)
    rows, cols = [], []
    for dv, du in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = (slice(0, height - dv), slice(max(0, -du), width - max(0, du)))
        b = (slice(dv, height), slice(max(0, du), width - max(0, -du)))
        both = valid[a] & valid[b]
        step = points[a] - points[b]
        close = np.einsum("ijk,ijk->ij", step, step) < join_m ** 2
        keep = both & close
        rows.append(index[a][keep])
        cols.append(index[b][keep])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(height * width, height * width))
    _, labels = connected_components(graph, directed=False)
    labels = labels.reshape(height, width)
    labels[~valid] = -1
    # Drop specks (a few stray pixels): then renumber the clusters 0..n-1.
    counts = np.bincount(labels[labels >= 0])
    keep = counts >= 20
    renumber = np.full(len(counts), -1)
    renumber[keep] = np.arange(keep.sum())
    return np.where(labels >= 0, renumber[np.maximum(labels, 0)], -1)


def _merge_enclosed(labels: np.ndarray, enclosed_share: float = 0.45) -> np.ndarray:
    """Merge a cluster into the one that surrounds it (a pear's top inside its body, seen from above).

    The top of an object seen over its wider lower part is cut off by a depth step;
    a separate object is rarely ringed by another, so a cluster whose outline
    lies mostly (`enclosed_share`) on one other cluster joins it.
    """
    counts = np.bincount(labels[labels >= 0])
    ids = [int(k) for k in np.flatnonzero(counts)]
    sizes = {k: int(counts[k]) for k in ids}
    for k in sorted(ids, key=sizes.get):
        mask = labels == k
        if not mask.any():
            continue
        u0, v0, u1, v1 = mask_box(mask)
        window = (slice(max(v0 - 4, 0), v1 + 4), slice(max(u0 - 4, 0), u1 + 4))
        local = mask[window]
        ring = cv2.dilate(local.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool) & ~local
        around = labels[window][ring]
        if not len(around):
            continue
        values, counts = np.unique(around, return_counts=True)
        best = int(np.argmax(np.where(values >= 0, counts, -1)))
        other = int(values[best])
        if other >= 0 and other != k and counts[best] >= enclosed_share * len(around) and sizes[other] > sizes[k]:
            labels[labels == k] = other
            sizes[other] += sizes[k]
    return labels


def _merge_end_to_end(labels: np.ndarray, heights: np.ndarray, max_step_m: float = 0.02,
                      boundary_ratio: float = 0.7) -> np.ndarray:
    """Merge two clusters that meet across their whole width with a small height step.

    A knife's 17 mm handle and 3 mm blade are cut apart by the depth step between
    them; they meet end to end, across the full width of the narrower one. Objects
    set beside each other meet along part of a side and, in these scenes, with a gap.
    """
    from scipy import ndimage
    slices = ndimage.find_objects(labels + 1)        # labels start at -1 (background)
    ids = [k for k in range(len(slices) - 1) if slices[k + 1] is not None]
    boxes = {k: (slices[k + 1][1].start, slices[k + 1][0].start, slices[k + 1][1].stop, slices[k + 1][0].stop)
             for k in ids}
    parent = {k: k for k in ids}

    def find(k):
        while parent[k] != k:
            k = parent[k]
        return k

    widths: dict[int, float] = {}
    kernel = np.ones((5, 5), np.uint8)
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            (au0, av0, au1, av1), (bu0, bv0, bu1, bv1) = boxes[a], boxes[b]
            if au0 > bu1 + 3 or bu0 > au1 + 3 or av0 > bv1 + 3 or bv0 > av1 + 3 or find(a) == find(b):
                continue
            window = (slice(max(min(av0, bv0) - 3, 0), max(av1, bv1) + 3),
                      slice(max(min(au0, bu0) - 3, 0), max(au1, bu1) + 3))
            ma, mb = labels[window] == a, labels[window] == b
            near_a = cv2.dilate(ma.astype(np.uint8), kernel).astype(bool)
            near_b = cv2.dilate(mb.astype(np.uint8), kernel).astype(bool)
            boundary = (near_a & mb) | (near_b & ma)
            if boundary.sum() < 4:
                continue
            for k, m in ((a, ma), (b, mb)):
                if k not in widths:
                    widths[k] = _width_px(m)
            step = abs(float(np.nanmedian(heights[window][near_b & ma])) - float(np.nanmedian(heights[window][near_a & mb])))
            if step <= max_step_m and _extent_px(boundary) >= boundary_ratio * min(widths[a], widths[b]):
                parent[find(b)] = find(a)
    for k in ids:
        root = find(k)
        if root != k:
            labels[labels == k] = root
    return labels


def colour_edges(rgb: np.ndarray, threshold: float = 22.0) -> np.ndarray:
    """Strong colour edges: Lab gradient magnitude above `threshold` (Delta-E units per pixel)."""
    lab = cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB).astype(np.float32)
    lab[..., 0] *= 100.0 / 255.0
    lab[..., 1:] -= 128.0
    magnitude = np.zeros(rgb.shape[:2], np.float32)
    for channel in range(3):
        gx = cv2.Sobel(lab[..., channel], cv2.CV_32F, 1, 0, ksize=3) / 4.0
        gy = cv2.Sobel(lab[..., channel], cv2.CV_32F, 0, 1, ksize=3) / 4.0
        magnitude += gx * gx + gy * gy
    return np.sqrt(magnitude) > threshold


def _width_px(mask: np.ndarray) -> float:
    """Twice the largest inscribed radius: the piece's width."""
    from scipy import ndimage
    return 2.0 * float(ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1].max())


def _extent_px(mask: np.ndarray) -> float:
    """Length of a pixel set along its principal axis (a boundary's length)."""
    points = np.argwhere(mask).astype(float)
    if len(points) < 2:
        return float(len(points))
    centred = points - points.mean(axis=0)
    axis = np.linalg.eigh(centred.T @ centred)[1][:, -1]
    projection = centred @ axis
    return float(projection.max() - projection.min() + 1.0)


def _split_by_colour(component: np.ndarray, edges: np.ndarray, min_piece_px: int,
                     boundary_ratio: float) -> list[np.ndarray]:
    """Cut a cluster along colour edges; keep pieces apart only across short boundaries."""
    from scipy import ndimage
    pieces_labels, count = ndimage.label(component & ~edges)
    if count < 2:
        return [component]
    sizes = ndimage.sum(np.ones_like(pieces_labels), pieces_labels, index=np.arange(1, count + 1))
    big = [k + 1 for k in range(count) if sizes[k] >= min_piece_px]
    if len(big) < 2:
        return [component]
    parent = {k: k for k in big}

    def find(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    grown = {k: cv2.dilate((pieces_labels == k).astype(np.uint8), np.ones((9, 9), np.uint8)).astype(bool)
             for k in big}
    widths = {k: _width_px(pieces_labels == k) for k in big}
    for i, a in enumerate(big):
        for b in big[i + 1:]:
            boundary = grown[a] & grown[b] & component
            if not boundary.any():
                continue
            if _extent_px(boundary) >= boundary_ratio * min(widths[a], widths[b]):
                parent[find(a)] = find(b)
    groups: dict[int, np.ndarray] = {}
    for k in big:
        root = find(k)
        groups[root] = groups.get(root, np.zeros_like(component)) | (pieces_labels == k)
    if len(groups) < 2:
        return [component]
    # Give every remaining pixel of the cluster (edges, small pieces) to the nearest group.
    seeds = np.zeros(component.shape, np.int32)
    for n, mask in enumerate(groups.values(), start=1):
        seeds[mask] = n
    _, (iv, iu) = ndimage.distance_transform_edt(seeds == 0, return_indices=True)
    nearest = seeds[iv, iu]
    return [component & (nearest == n) for n in range(1, len(groups) + 1)]


def grown(mask: np.ndarray, pixels: int) -> np.ndarray:
    """The mask dilated by `pixels` in every direction (a square neighbourhood)."""
    return cv2.dilate(mask.astype(np.uint8), np.ones((2 * pixels + 1, 2 * pixels + 1), np.uint8)).astype(bool)


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(u0, v0, u1, v1) of a non-empty mask, exclusive at the far end."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    return int(cols[0]), int(rows[0]), int(cols[-1]) + 1, int(rows[-1]) + 1


def segment(rgb: np.ndarray, depth_m: np.ndarray, K: CameraIntrinsics, X_WC: np.ndarray,
            join_m: float = 0.01, colour_threshold: float = 22.0, min_piece_px: int = 400,
            boundary_ratio: float = 0.5) -> Segmentation:
    """Object instances in one RGB-D frame (nothing but the image, its depth and the camera pose)."""
    rgb = np.ascontiguousarray(rgb[..., :3], dtype=np.uint8)
    points = depth_to_points(depth_m, K, X_WC)
    flat = points.reshape(-1, 3)
    table = fit_table_plane(flat, X_WC[:3, 3])
    if table is None:
        empty = np.zeros(depth_m.shape, bool)
        return Segmentation([], None, points, empty, reason="no table plane in the depth image", image=rgb,
                            X_WC=np.asarray(X_WC, float))
    valid = np.all(np.isfinite(points), axis=-1)
    heights = np.where(valid, table.height(np.nan_to_num(points)), np.nan)
    on_table = valid & (np.abs(heights) < TABLE_DISTANCE_M)
    foreground = valid & (heights > MIN_HEIGHT_M) & (heights < MAX_HEIGHT_M)
    if on_table.any():
        # Only what stands over the table top (not beside it).
        table_pixels = np.argwhere(on_table)
        (v0, u0), (v1, u1) = table_pixels.min(axis=0), table_pixels.max(axis=0)
        region = np.zeros_like(foreground)
        region[v0:v1 + 1, u0:u1 + 1] = True
        foreground &= region
    labels = _merge_end_to_end(_merge_enclosed(_grid_components(foreground, points, join_m)), heights)
    edges = colour_edges(rgb, colour_threshold)
    instances: list[Instance] = []
    for label in np.flatnonzero(np.bincount(labels[labels >= 0])):
        component = labels == label
        if component.sum() < MIN_INSTANCE_PX:
            continue
        u0, v0, u1, v1 = mask_box(component)
        u0, v0, u1, v1 = max(u0 - 3, 0), max(v0 - 3, 0), u1 + 3, v1 + 3
        crop = component[v0:v1, u0:u1]
        for piece_crop in _split_by_colour(crop, edges[v0:v1, u0:u1], min_piece_px, boundary_ratio):
            if piece_crop.sum() < MIN_INSTANCE_PX:
                continue
            piece = np.zeros_like(component)
            piece[v0:v1, u0:u1] = piece_crop
            a0, b0, a1, b1 = mask_box(piece_crop)
            window = (slice(v0, v1), slice(u0, u1))       # every pixel of the piece is in it, in the same order
            instances.append(Instance(len(instances), piece, (u0 + a0, v0 + b0, u0 + a1, v0 + b1),
                                      points[window][piece_crop], heights[window][piece_crop],
                                      rgb[window][piece_crop]))
    return Segmentation(instances, table, points, foreground, image=rgb, X_WC=np.asarray(X_WC, float))
