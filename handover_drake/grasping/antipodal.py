"""Antipodal grasp candidates for the 2F-85-class gripper on a point cloud with normals.

The default robot-grasp backend (the paper uses Contact-GraspNet). A contact p1
with outward normal n1 is paired with the farthest point p2 across the object
along -n1 whose normal also lies in the friction cone of the line p1-p2; the
grasp closes along that baseline with several approach directions around it.
Each candidate's fingers and palm (boxes in the grasp frame) are checked against
the scene cloud and the table plane. A grasp is kept as Contact-GraspNet writes
one (contact point, approach, baseline, width) and as X_WG (x: closing
direction, z: approach, origin between the pads).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from handover_drake.grasping.point_grid import PointGrid, boxes_hit, farthest_partners
from handover_drake.gripper import (
    CAMERA_BOX,
    FINGER_BACK_M,
    FINGER_HALF_WIDTH_M,
    FINGER_THICKNESS_M,
    PAD_HALF_DEPTH_M,
    PALM_BOX,
)
from handover_drake.gripper import STROKE_M as MAX_WIDTH_M

WRIST_BOX = ((-0.045, 0.045), (-0.045, 0.045), (-0.235, -0.135))       # the arm's wrist behind tool0
WIDTH_MARGIN_M = 0.004
APPROACH_ROOM_M = 0.008         # a grasp whose open fingers pass closer than this to the object ranks lower
SHIFTS_M = (0.0, 0.006, 0.012, 0.017)  # how far the pads may slide back along the approach, past where the
                                       # tips clear the table (`table_shifts`), for a neighbour in the way
MAX_SHIFT_M = 0.0175            # ... at most: the contacts stay 0.5 mm inside the pads' tips (a 3 mm blade's do)
EXTRA_SEED_ROUNDS = 3           # more first contacts for an object whose contacts rarely pair (`antipodal_pairs`)
EDGE_TILTS_DEG = (15.0, 20.0, 25.0, 30.0)  # a chord's tilts from the contacts' normals (`edge_pairs`): at most 30
                                            # degrees, where the squeeze alone takes 0.58 of the pads' 0.8 friction
EDGE_INSET_M = 0.0005           # a chord's contacts this far inside the pads' side edges
TABLE_CLEARANCE_M = 0.0005      # the gripper at a grasp stays this far above the table (`collides_many`); a low
                                # object's grasp slides back until its finger tips are just there (`table_shifts`):
                                # a 3 mm knife blade held 0.5 mm inside the pads' tips leaves 0.5 mm (with 2 mm, no
                                # grasp from above reached a blade: e2e validation lost two knives and a spatula)
FINGER_OUTSIDE_MARGIN_M = 0.004  # each finger's outer face grown by this against the scene cloud (not the table,
                                 # a known plane): the camera sees a neighbour from above, its rim and not the side
                                 # below it, so a finger passing between the object and a neighbour's wall (a clamp
                                 # against a frying pan's) came down on the wall; the inner faces, which meet the
                                 # object, are not grown


@dataclass(frozen=True)
class GraspCandidate:
    """One robot grasp: Contact-GraspNet's parameters and the gripper pose."""

    contact_W: np.ndarray       # p1, on the object
    approach_W: np.ndarray      # unit, the gripper's z (from palm to finger tips)
    baseline_W: np.ndarray      # unit, the gripper's x (closing direction, p1 -> p2)
    width_m: float              # opening needed (contact distance plus a margin)
    X_WG: np.ndarray            # 4 x 4
    quality: float              # antipodal alignment x centring x room for the open fingers, in [0, 1]
    edge_tan: float = 0.0       # a chord at the pads' side edges (`edge_pairs`): tan of the contacts' normals
                                # from the closing axis, signed along the grasp's y (the pads' side); 0: centred


def cross3(a, b) -> np.ndarray:
    """`np.cross` of 3-vectors (any leading shape, broadcast): the same products and differences, bit for
    bit, without its axis handling (a sixth of the planner's sampling time went to it)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def grasp_pose(centre: np.ndarray, baseline: np.ndarray, approach: np.ndarray) -> np.ndarray:
    x = baseline / np.linalg.norm(baseline)
    z = approach - (approach @ x) * x
    z /= np.linalg.norm(z)
    X = np.eye(4)
    X[:3, 0], X[:3, 1], X[:3, 2], X[:3, 3] = x, cross3(z, x), z, centre
    return X


def grasp_poses(centres: np.ndarray, baseline: np.ndarray, approaches: np.ndarray) -> np.ndarray:
    """`grasp_pose` for N centres and approaches about one baseline, at once (N x 4 x 4)."""
    x = baseline / np.linalg.norm(baseline)
    z = approaches - (approaches @ x)[:, None] * x
    z /= np.linalg.norm(z, axis=1)[:, None]
    X = np.zeros((len(z), 4, 4))
    X[:, :3, 0], X[:, :3, 2], X[:, :3, 3], X[:, 3, 3] = x, z, centres, 1.0
    X[:, :3, 1] = cross3(z, x)
    return X


def gripper_boxes(width_m: float, outside_m: float = 0.0) -> list[tuple[tuple[float, float], ...]]:
    """Axis-aligned boxes of the fingers and palm in the grasp frame, for an opening width; the fingers'
    outer faces `outside_m` further out."""
    half = width_m / 2
    finger_z = (-FINGER_BACK_M, PAD_HALF_DEPTH_M)
    finger_y = (-FINGER_HALF_WIDTH_M, FINGER_HALF_WIDTH_M)
    thickness = FINGER_THICKNESS_M + outside_m
    return [((half, half + thickness), finger_y, finger_z),
            ((-half - thickness, -half), finger_y, finger_z), PALM_BOX, CAMERA_BOX, WRIST_BOX]


def box_corners(box) -> np.ndarray:
    return np.array([[x, y, z] for x in box[0] for y in box[1] for z in box[2]])


@functools.lru_cache(maxsize=512)
def _gripper_geometry(width_mm: int, inflate_mm: int = 0,
                      outside_um: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(corners (8 B, 3), lows (B, 3), highs (B, 3)) of the gripper's B boxes at a width, grown by a margin: the
    corners for the table, the bounds for the scene cloud (the fingers' outer faces `outside_um` further out)."""
    grow = inflate_mm / 1000.0
    boxes = [tuple((lo - grow, hi + grow) for lo, hi in box) for box in gripper_boxes(width_mm / 1000.0)]
    against_scene = [tuple((lo - grow, hi + grow) for lo, hi in box)
                     for box in gripper_boxes(width_mm / 1000.0, outside_um / 1e6)]
    corners = np.vstack([box_corners(box) for box in boxes])
    return (corners, np.array([[b[0] for b in box] for box in against_scene]),
            np.array([[b[1] for b in box] for box in against_scene]))


def collides_many(X_WGs: np.ndarray, width_m: float | np.ndarray, scene: PointGrid | None,
                  table_normal: np.ndarray | None, table_offset: float, clearance_m: float = TABLE_CLEARANCE_M,
                  max_points: int = 2, inflate_m: float = 0.0,
                  outside_m: float = FINGER_OUTSIDE_MARGIN_M) -> np.ndarray:
    """(N,) True where a gripper pose (N, 4, 4), opened to `width_m` (one, or (N,) each its own), dips below the
    table (plus clearance) or holds more than `max_points` scene points in one of its boxes
    (`point_grid.boxes_hit`), the fingers' outer faces `outside_m` further out against the scene."""
    if np.ndim(width_m) == 1:
        hit = np.zeros(len(X_WGs), bool)
        millimetres = np.ceil(np.asarray(width_m, float) * 1000.0)
        for width_mm in np.unique(millimetres):
            group = np.flatnonzero(millimetres == width_mm)
            hit[group] = collides_many(X_WGs[group], width_mm / 1000.0, scene, table_normal, table_offset,
                                       clearance_m, max_points, inflate_m, outside_m)
        return hit
    R, p = X_WGs[:, :3, :3], X_WGs[:, :3, 3]
    corners, lows, highs = _gripper_geometry(int(np.ceil(width_m * 1000.0)), int(round(inflate_m * 1000.0)),
                                             int(round(outside_m * 1e6)))
    hit = np.zeros(len(X_WGs), bool)
    if table_normal is not None:
        heights = (corners @ (R.transpose(0, 2, 1) @ table_normal).T).T + (p @ table_normal + table_offset)[:, None]
        hit |= np.any(heights < clearance_m, axis=1)
    check = np.flatnonzero(~hit)
    if scene is None or not scene.n or not len(check):
        return hit
    hit[check] = boxes_hit(scene, R[check], p[check], lows, highs, max_points)
    return hit


def table_shifts(X_WGs: np.ndarray, width_m: float, table_normal: np.ndarray | None, table_offset: float,
                 clearance_m: float = TABLE_CLEARANCE_M + 1e-5) -> np.ndarray:
    """(N,) how far back along its approach each gripper pose (N, 4, 4) must slide for all of the gripper to
    stay `clearance_m` above the table: 0 if it does already, inf if sliding back does not lift it (a level
    or rising approach). Exact, so a low object's pads reach as deep as the table lets them (on a grid of
    shifts, 6 mm steps, a scissors' grasp stopped with the tips 4 mm up and the blades in the pads' last
    8 mm). `clearance_m` a hair above the collision check's, which the shifted pose then passes."""
    if table_normal is None:
        return np.zeros(len(X_WGs))
    R, p = X_WGs[:, :3, :3], X_WGs[:, :3, 3]
    corners = _gripper_geometry(int(np.ceil(width_m * 1000.0)))[0]
    lowest = np.min(corners @ (R.transpose(0, 2, 1) @ table_normal).T, axis=0) + p @ table_normal + table_offset
    deficit = clearance_m - lowest
    rise = -(R[:, :, 2] @ table_normal)            # height gained per metre slid back
    with np.errstate(divide="ignore", invalid="ignore"):
        need = np.where(rise > 1e-3, deficit / rise, np.inf)
    return np.where(deficit <= 0.0, 0.0, need)


def depth_shifts(centres: np.ndarray, baseline: np.ndarray, approaches: np.ndarray, width_m: float,
                 table_normal: np.ndarray | None, table_offset: float) -> np.ndarray:
    """(N, len(SHIFTS_M)) the shifts back along the approach to try, in order, for pads centred on `centres`
    (N, 3) approaching along `approaches` (N, 3): where the tips just clear the table (`table_shifts`), then
    each of `SHIFTS_M` beyond it (a neighbour in the way), at most `MAX_SHIFT_M`; NaN rows where the table
    needs more."""
    return _shift_tries(table_shifts(grasp_poses(centres, baseline, approaches), width_m, table_normal, table_offset))


def _shift_tries(base: np.ndarray) -> np.ndarray:
    """`depth_shifts` from where the tips just clear the table."""
    shifts = np.minimum(base[:, None] + np.asarray(SHIFTS_M)[None, :], MAX_SHIFT_M)
    shifts[base > MAX_SHIFT_M] = np.nan
    return shifts


def free_shifts(centres: np.ndarray, baseline: np.ndarray, approaches: np.ndarray, width_m: float,
                scene: PointGrid | None, table_normal: np.ndarray | None, table_offset: float,
                refine: int = 3, outside_m: float = FINGER_OUTSIDE_MARGIN_M) -> np.ndarray:
    """(N,) the least shift back along each approach at which the gripper is free of the table and the
    scene, NaN where none up to `MAX_SHIFT_M` is: the tries of `depth_shifts` in order, the first free one
    then narrowed by bisection toward the blocked try before it (`refine` halvings of the 6 mm step). A
    can's rim pinched from above: the finger in the recess stops just above the lid, not up to 6 mm
    short of it with the rim in the pads' last millimetre. `free_shifts_of_pairs` for many pairs at once."""
    return free_shifts_of_pairs([(centres, baseline, approaches, width_m)], scene, table_normal, table_offset,
                                refine, outside_m)[0]


def free_shifts_of_pairs(pairs: list, scene: PointGrid | None, table_normal: np.ndarray | None,
                         table_offset: float, refine: int = 3,
                         outside_m: float = FINGER_OUTSIDE_MARGIN_M) -> list[np.ndarray]:
    """`free_shifts` for each of `pairs` ((centres (n, 3), baseline, approaches (n, 3), width) each), every
    try and bisection step one collision check over all of their poses (a pair at a time, its few poses a
    call, the checks' per-call cost was most of the sampling's)."""
    if not pairs:
        return []
    pairs = [(np.asarray(c, float).reshape(-1, 3), b, np.asarray(a, float).reshape(-1, 3), w) for c, b, a, w in pairs]
    centres, approaches = np.vstack([c for c, *_ in pairs]), np.vstack([a for _, _, a, _ in pairs])
    sizes = [len(c) for c, *_ in pairs]
    widths = np.repeat([w for *_, w in pairs], sizes)
    # Per pair, as one pair at a time did (a pose's rotation does not change as it slides back).
    per_pair = [grasp_poses(c, b, a) for c, b, a, _ in pairs]
    poses = np.concatenate(per_pair)
    tries = _shift_tries(np.concatenate([table_shifts(X, w, table_normal, table_offset)
                                         for X, (*_, w) in zip(per_pair, pairs)]))

    def free(index: np.ndarray, shift: np.ndarray) -> np.ndarray:
        moved = poses[index].copy()
        moved[:, :3, 3] = centres[index] - shift[:, None] * approaches[index]
        return ~collides_many(moved, widths[index], scene, table_normal, table_offset, outside_m=outside_m)

    found, blocked = np.full(len(centres), np.nan), np.full(len(centres), np.nan)
    todo = ~np.isnan(tries[:, 0])
    for k in range(tries.shape[1]):
        index = np.flatnonzero(todo)
        if not len(index):
            break
        ok = free(index, tries[index, k])
        found[index[ok]] = tries[index[ok], k]
        if k > 0:
            blocked[index[ok]] = tries[index[ok], k - 1]
        todo[index[ok]] = False
    index = np.flatnonzero(~np.isnan(blocked))
    low, high = blocked[index], found[index]
    for _ in range(refine if len(index) else 0):
        middle = 0.5 * (low + high)
        ok = free(index, middle)
        high, low = np.where(ok, middle, high), np.where(ok, low, middle)
    found[index] = high
    return np.split(found, np.cumsum(sizes)[:-1])


def collides(X_WG: np.ndarray, width_m: float, scene_W: np.ndarray | PointGrid, table_normal: np.ndarray | None,
             table_offset: float, clearance_m: float = TABLE_CLEARANCE_M, max_points: int = 2, inflate_m: float = 0.0) -> bool:
    """True if the gripper's boxes dip below the table (plus clearance) or hold scene points.

    `scene_W` may be a prebuilt `PointGrid` of the scene points (much faster over many poses).
    """
    scene = scene_W if isinstance(scene_W, PointGrid) else PointGrid(scene_W)
    return bool(collides_many(X_WG[None], width_m, scene, table_normal, table_offset, clearance_m, max_points,
                              inflate_m)[0])


def seed_indices(count: int, rng: np.random.Generator, samples: int, seeds: np.ndarray | None = None) -> np.ndarray:
    """Which points start a contact pair: `samples` of them, most from the `seeds` mask when given.

    A preference leaves only part of the object to the robot (Algorithm 2 feeds that region to the
    grasp network): `samples` first contacts come from it, and a third as many from anywhere, so a
    pair may still start on the far side of a thin region.
    """
    if seeds is None or not seeds.any():
        return rng.choice(count, size=min(samples, count), replace=False)
    inside = np.flatnonzero(seeds)
    chosen = rng.choice(inside, size=min(samples, len(inside)), replace=False)
    rest = np.setdiff1d(np.arange(count), chosen)
    extra = rng.choice(rest, size=min(samples // 3, len(rest)), replace=False) if len(rest) else rest
    return np.concatenate([chosen, extra])


def antipodal_pairs(points: np.ndarray, normals: np.ndarray, rng: np.random.Generator, samples: int,
                    friction: float = 0.8, line_radius_m: float = 0.003,
                    seeds: np.ndarray | None = None, unpaired: list | None = None) -> list[tuple[int, int, float]]:
    """(i, j, alignment) contact pairs inside both friction cones, width within the stroke.

    `samples` first contacts (`seed_indices`); where fewer than a quarter of them pair up (a can wider than
    the stroke pairs only on its 5 mm rim, about one contact in twelve), up to `EXTRA_SEED_ROUNDS` more
    rounds of as many untried contacts (from `seeds` when given), until a quarter of `samples` have paired.
    `unpaired`: when given, the first contacts tried that found no partner are appended to it.
    """
    grid = PointGrid(points, cell_m=4 * line_radius_m)
    cone = np.cos(np.arctan(friction))
    steps = np.arange(0.004, MAX_WIDTH_M - WIDTH_MARGIN_M, 0.003)
    pairs = []
    tried = np.zeros(len(points), bool)
    batch = seed_indices(len(points), rng, samples, seeds)
    for _ in range(EXTRA_SEED_ROUNDS + 1):
        tried[batch] = True
        # Each first contact's line into the object (along -n1), the farthest point within 3 mm of it.
        lines = points[batch][:, None, :] - steps[None, :, None] * normals[batch][:, None, :]
        partners, alignment = farthest_partners(grid, normals, batch, lines, line_radius_m, cone, 0.004,
                                                MAX_WIDTH_M - WIDTH_MARGIN_M)
        pairs += [(int(i), int(j), float(a)) for i, j, a in zip(batch, partners, alignment) if j >= 0]
        if unpaired is not None:
            unpaired += [int(i) for i, j in zip(batch, partners) if j < 0]
        pool = np.flatnonzero(~tried & (seeds if seeds is not None and seeds.any() else True))
        if len(pairs) >= samples // 4 or not len(pool):
            break
        batch = rng.choice(pool, size=min(samples, len(pool)), replace=False)
    return pairs


def narrowest_antipodal_width(points: np.ndarray, normals: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0]),
                              friction: float = 0.8, samples: int = 200, line_radius_m: float = 0.003,
                              max_width_m: float = 0.3, max_tilt: float = 0.5, quantile: float = 0.0) -> float:
    """The narrowest width across the object at which a pair of contacts lies in both friction cones, as
    `antipodal_pairs` pairs them (the farthest point along -n1 across the whole object) but with no stroke
    limit, closing within 30 degrees of the table's plane (`max_tilt`: |closing . up|; a pinch across the
    height of an object standing on the table would need a finger under it), over `samples` points
    chosen by a fixed seed; inf if no pair. A can 86 mm across: 86 mm everywhere. `quantile`: the
    width that share of the sampled points' pairs is narrower than, not the narrowest of them (a scan's
    stray inner faces pair a few points of a 10 cm ball 4.5 cm apart)."""
    from scipy.spatial import cKDTree
    if not len(points):
        return float("inf")
    tree = cKDTree(points)
    cone = np.cos(np.arctan(friction))
    steps = np.arange(0.004, max_width_m, 0.003)
    widths = []
    for i in np.random.default_rng(0).choice(len(points), size=min(samples, len(points)), replace=False):
        p1, n1 = points[i], normals[i]
        groups = tree.query_ball_point(p1[None, :] - steps[:, None] * n1[None, :], line_radius_m)
        near = np.unique(np.concatenate([np.asarray(g, dtype=np.int64) for g in groups]))
        if not len(near):
            continue
        d = points[near] - p1
        distance = np.linalg.norm(d, axis=1)
        u = d / np.maximum(distance, 1e-12)[:, None]
        ok = (distance >= 0.004) & (-(u @ n1) >= cone) & (np.einsum("ij,ij->i", normals[near], u) >= cone)
        if ok.any():
            k = np.flatnonzero(ok)[np.argmax(distance[ok])]
            if abs(float(u[k] @ up)) <= max_tilt:
                widths.append(float(distance[k]))
    if not widths:
        return float("inf")
    return float(np.quantile(widths, quantile, method="lower"))     # quantile 0: the narrowest


def edge_pairs(points: np.ndarray, normals: np.ndarray, firsts: np.ndarray, friction: float = 0.8,
               line_radius_m: float = 0.003) -> list[tuple[int, int, float, np.ndarray, float]]:
    """(i, j, alignment, y_out, tan) chords for first contacts that pair with nothing along -n1 within the stroke:
    lines tilted from -n1 by each of `EDGE_TILTS_DEG` toward four tangents (the least tilt that pairs, per
    tangent), kept where both contacts' normals lean the same way off the chord (`y_out`, unit, across it).
    Flat pads centred on such a chord meet the object's bulge between the contacts; slid along their width
    until the contacts sit at their side edges (`EDGE_INSET_M`) they close on the contacts alone. A fish can
    85.6 mm across, wider than the stroke through its axis, is taken across an 80 mm chord with its whole
    side in the pads' depth instead of its 4 mm rim at their tips. `tan`: of the contacts' normals from the
    chord (the pads' squeeze pushes the object that much sideways, toward -y_out, against friction)."""
    firsts = np.asarray(firsts, np.int64)
    if not len(firsts):
        return []
    grid = PointGrid(points, cell_m=4 * line_radius_m)
    cone = np.cos(np.arctan(friction))
    steps = np.arange(0.004, MAX_WIDTH_M - WIDTH_MARGIN_M, 0.003)
    n1 = normals[firsts]
    helper = np.where(np.abs(n1[:, 2:3]) < 0.9, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    t1 = cross3(n1, helper)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = cross3(n1, t1)
    chords, max_tan = [], float(np.tan(np.radians(max(EDGE_TILTS_DEG))))
    for tangent in (t1, -t1, t2, -t2):
        found = np.full(len(firsts), -1)
        for tilt in np.radians(EDGE_TILTS_DEG):
            todo = np.flatnonzero(found < 0)
            if not len(todo):
                break
            line = -n1[todo] * np.cos(tilt) + tangent[todo] * np.sin(tilt)
            lines = points[firsts[todo]][:, None, :] + steps[None, :, None] * line[:, None, :]
            partners, _ = farthest_partners(grid, normals, firsts[todo], lines, line_radius_m, cone, 0.004,
                                            MAX_WIDTH_M - WIDTH_MARGIN_M)
            found[todo] = partners
        for i, j in zip(firsts, found):
            if j < 0:
                continue
            b = points[j] - points[i]
            b /= np.linalg.norm(b)
            out1, out2 = normals[i] - (normals[i] @ b) * b, normals[j] - (normals[j] @ b) * b
            size = float(np.linalg.norm(out1))
            if size < 1e-6 or out2 @ out1 <= 0.0:
                continue
            cosines = np.array([-(normals[i] @ b), normals[j] @ b])
            tan = float(np.mean(np.sqrt(np.maximum(1.0 - cosines ** 2, 0.0)) / np.maximum(cosines, 1e-6)))
            if tan > max_tan:                    # the partner within the line's 3 mm leans more than its tilt
                continue
            chords.append((int(i), int(j), float(cosines.mean()), out1 / size, tan))
    return chords


def sample_grasps(points: np.ndarray, normals: np.ndarray, scene_W: np.ndarray, table_normal: np.ndarray | None,
                  table_offset: float, rng: np.random.Generator, samples: int = 120, approaches: int = 8,
                  friction: float = 0.8, up: np.ndarray = np.array([0.0, 0.0, 1.0]),
                  max_candidates: int = 2000, seeds: np.ndarray | None = None,
                  outside_m: float = FINGER_OUTSIDE_MARGIN_M, chords: bool = False) -> list[GraspCandidate]:
    """Collision-free antipodal candidates (at most `max_candidates`), best quality first; with `chords`, an
    object wider than the stroke almost everywhere gets chords at the pads' side edges too (`edge_pairs`).

    `seeds`: (N,) mask of the points the robot may hold (see `seed_indices`); None: all of them. `outside_m`:
    the fingers' outer faces this much further out against the scene (`FINGER_OUTSIDE_MARGIN_M`).
    """
    centroid = points.mean(axis=0)
    # Only the scene near the object can touch the gripper (fingers and palm reach about 0.2 m).
    scene_W = PointGrid(scene_W[np.linalg.norm(scene_W - centroid, axis=1) < 0.2])
    extent = max(float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))), 1e-3)

    def pair(i: int, j: int) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, float, float]:
        """(p1, baseline, width, middle, centring, room) of a contact pair."""
        p1, p2 = points[i], points[j]
        width = float(np.linalg.norm(p2 - p1)) + WIDTH_MARGIN_M
        middle = 0.5 * (p1 + p2)
        centring = float(np.exp(-np.linalg.norm(middle - centroid) / (0.5 * extent)))
        # The open fingers pass the object with (stroke - width) / 2 to spare on each side: a few
        # millimetres of tracking error knock a light object over before the fingers close.
        room = float(np.clip((MAX_WIDTH_M - width) / 2 / APPROACH_ROOM_M, 0.25, 1.0))
        return p1, (p2 - p1) / np.linalg.norm(p2 - p1), width, middle, centring, room

    pairs = []
    unpaired: list[int] = []
    straight = antipodal_pairs(points, normals, rng, samples, friction, seeds=seeds, unpaired=unpaired)
    for i, j, alignment in straight:
        p1, baseline, width, centre, centring, room = pair(i, j)
        helper = up if abs(baseline @ up) < 0.9 else np.array([1.0, 0.0, 0.0])
        u = cross3(baseline, helper)
        u /= np.linalg.norm(u)
        v = cross3(baseline, u)
        thetas = 2 * np.pi * np.arange(approaches) / approaches
        directions = np.cos(thetas)[:, None] * u + np.sin(thetas)[:, None] * v
        directions = directions[directions @ up <= 0.2]           # never from below the object
        if len(directions):
            pairs.append((p1, baseline, width, centre, directions, alignment * centring, room,
                          np.zeros(len(directions))))
    if chords and len(unpaired) > 3 * len(straight):
        # Wider than the stroke almost everywhere (three first contacts in four pair with nothing within it):
        # chords at the pads' side edges (`edge_pairs`), approached across the chord and its side.
        for i, j, alignment, out, tan in edge_pairs(points, normals, np.array(unpaired[:samples]), friction):
            p1, baseline, width, middle, centring, room = pair(i, j)
            across = cross3(baseline, out)
            directions = np.array([across, -across])
            keep = directions @ up <= 0.2
            if not keep.any():
                continue
            # y_G = approach x baseline: +out for `across`, -out for its opposite; the tan signed along y_G.
            pairs.append((p1, baseline, width, middle + (FINGER_HALF_WIDTH_M - EDGE_INSET_M) * out,
                          directions[keep], alignment * centring, room, np.array([tan, -tan])[keep]))
    if not pairs:
        return []
    # A low object, or its own lid in the way (a can's rim pinched from above): slide the pads back along the
    # approach (the contact stays on the pads) as little as frees the gripper (`free_shifts`), every pair at once.
    shifts = free_shifts_of_pairs([(np.tile(centre, (len(directions), 1)), baseline, directions, width)
                                   for _, baseline, width, centre, directions, *_ in pairs],
                                  scene_W, table_normal, table_offset, outside_m=outside_m)
    candidates = []
    for (p1, baseline, width, centre, directions, aligned, room, edge_tans), shift_of in zip(pairs, shifts):
        if len(candidates) >= max_candidates:
            break
        for direction, shift, edge_tan in zip(directions, shift_of, edge_tans):
            if np.isnan(shift):
                continue
            X_WG = grasp_pose(centre - shift * direction, baseline, direction)
            candidates.append(GraspCandidate(p1.copy(), X_WG[:3, 2].copy(), baseline, width, X_WG,
                                             float(aligned * (1.0 - shift / 0.05) * room), float(edge_tan)))
    return sorted(candidates, key=lambda c: -c.quality)
