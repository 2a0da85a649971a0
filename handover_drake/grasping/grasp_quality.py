"""How well a parallel-jaw grasp resists its load: the pads' patches against the object's weight.

A planning stage of its own (`planner.rank` uses it in every setting). Each pad presses the object
with the grip force F over a contact patch: its height `h` along the approach (within the pads' 36 mm
depth) and its length `L` along the pads' 22 mm width, read off the object's completed cloud: its
points within `CONTACT_BAND_M` of the pad's face once closed (`pad_patches`: the levers of the tilts and the
engagement; the twist's is where the pad presses, below). The load is the object's weight at its estimated
centre of mass
(the cloud's centroid; the weight from its convex hull, `grip_force.hull_weight_n`), times
(1 + a / g) for the lift's upward acceleration a. At the grasp frame G (x closing, y along the pads'
width, z along the approach) it is a force f and a moment tau = (c - p_G) x f. What the two pads resist:

* sliding and twisting (soft-finger contacts, the elliptic limit surface of each patch): the force
  across the closing axis, |f_yz| <= 2 mu F, and the twist about it through the pads' pressure centres,
  |tau_x| <= mu F (r1 + r2), with r a pad's pressure-weighted mean distance from its centre
  (`pad_pressure`: where the soft pad is actually pressed in, an 11 mm strip on a 2 cm bar, a 15 mm disc
  on a 3 cm ball; the patch within 4 mm of the faces gave a 3 cm ball twice the lever, and a ball the
  simulator turned out of the pads passed); combined
  sqrt((|f_yz| / 2 mu F)^2 + (tau_x / mu F (r1 + r2))^2) <= 1 (Howe and Cutkosky, "Practical force-motion
  models for sliding manipulation", IJRR 1996, the ellipse approximation);
* tilting about the two axes across the closing axis: the pressure's centre moves within the patches,
  so |tau_y| <= F h and |tau_z| <= F L (the two pads push in opposite directions from opposite ends).

`utilisation` is the largest of these ratios: above 1 the object slides, turns or tilts out of the
pads. `engagement` is how much of the pads' depth the object fills (h over 36 mm): a 3 mm blade
pinched at the pads' lower edge, where a compliant pad's pressure falls to nothing, holds less than
the same load in the pads' middle: the part of the patch within `EDGE_BAND_M` (the pad's half
thickness, where the pressure field of a 6 mm compliant pad is bounded by the distance to its tip
face and its gradient turns toward the tip) counts half, in the engagement and in the tilt's lever.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from handover_drake.grasping.antipodal import FINGER_HALF_WIDTH_M, PAD_HALF_DEPTH_M, WIDTH_MARGIN_M, cross3
from handover_drake.grasping.grip_force import GRAVITY_DIRECTION_W
from handover_drake.gripper import PAD_FIELD_PAST_TIP_M, PAD_MODULUS_PA
from handover_drake.perception.segmentation import TablePlane

G_M_S2 = 9.81
LIFT_ACCEL_M_S2 = 2.0     # the lift's upward acceleration the grasp is sized for. Measured (gripper, 50 ms mean)
                          # on three Table 6 tuning lifts: peak 2.2 (cup), 1.8 (banana), 1.4 m/s2 (the 0.9 kg drill);
                          # braking at the top 0.6-0.7
CONTACT_BAND_M = WIDTH_MARGIN_M / 2 + 0.002   # how far inside a pad's face, once closed, the object touches it
EDGE_BAND_M = 0.003       # the pads' half thickness: within it of their tip face the pressure falls away
PAD_STIFFNESS_PA_PER_M = PAD_MODULUS_PA / PAD_FIELD_PAST_TIP_M   # pressure per metre a pad is pressed in
SURFACE_BAND_M = 0.006    # the object's surface facing a pad: within this of its nearest point (`pad_pressure`)
ENVELOPE_CELL_M = 0.002   # the grid the surface facing a pad is read on (the cloud's spacing) ...
PRESSURE_CELL_M = 0.001   # ... and the grid its pressure is summed on


@dataclass(frozen=True)
class LoadCheck:
    """What share of what the pads resist the load needs (<= 1 holds), and how deep the object sits."""

    utilisation: float          # the largest of the three below
    slide_twist: float          # across the closing axis and about it (the limit surface)
    tilt: float                 # about the two axes across the closing axis
    engagement: float           # the patch's height over the pads' depth, 0..1
    patch_m: tuple[float, float]  # (height along the approach, length along the pads' width)


def _on_the_pads(X_WG: np.ndarray, points_W: np.ndarray) -> np.ndarray:
    """The cloud's points across the pads' faces (within their width and depth), in the grasp frame."""
    local = (np.asarray(points_W, float).reshape(-1, 3) - X_WG[:3, 3]) @ X_WG[:3, :3]
    return local[(np.abs(local[:, 1]) <= FINGER_HALF_WIDTH_M) & (np.abs(local[:, 2]) <= PAD_HALF_DEPTH_M)]


def pad_patches(local: np.ndarray, width_m: float) -> np.ndarray:
    """Each pad's contact patch on the cloud, (2, 4): (near, far) along the approach and (low, high) along
    the pads' width, in the grasp frame, m; NaN where a pad touches nothing. `local`: the points across the
    pads' faces in the grasp frame (`_on_the_pads`). The patch is the object's points within `CONTACT_BAND_M`
    of the pad's face once closed (the grasp's width keeps 2 mm a side; the pads sink about 2 mm into what
    they squeeze)."""
    patches = np.full((2, 4), np.nan)
    for k, sign in enumerate((1.0, -1.0)):
        touching = local[sign * local[:, 0] >= width_m / 2 - CONTACT_BAND_M]
        if len(touching):
            patches[k] = (touching[:, 2].min(), touching[:, 2].max(), touching[:, 1].min(), touching[:, 1].max())
    return patches


@dataclass(frozen=True)
class PadPressure:
    """One pad's pressure on the object once it squeezes with its force: where it presses and how far its
    friction's lever reaches against a twist about the closing axis."""

    centre_m: tuple[float, float]   # the pressure's centre on the pad face (along the pads' width, along the approach)
    torsion_m: float                # the pressure-weighted mean distance from it: twist resisted = mu F x this
    area_m2: float                  # where the pad presses


def _cell_index(values: np.ndarray, low: float, cell: float, count: int) -> np.ndarray:
    return np.clip(np.floor((values - low) / cell).astype(int), 0, count - 1)


def pad_pressure(X_WG: np.ndarray, width_m: float, points_W: np.ndarray, force_n: float, sign: float,
                 reach_m: float | None = None,
                 stiffness_pa_per_m: float = PAD_STIFFNESS_PA_PER_M) -> PadPressure | None:
    """The pressure of the pad on the `sign` side of the closing axis (+1: +x) squeezing the object's cloud with
    `force_n`, None where it touches nothing: an elastic foundation (pressure = stiffness x how far the pad is
    pressed in, the pads' own hydroelastic field; K. L. Johnson, Contact Mechanics, 1985, the Winkler
    foundation), the object rigid. The object's surface facing the pad is read off the cloud on a 2 mm grid
    (each cell's point nearest the pad, within `SURFACE_BAND_M` of the nearest of all), smoothed by a quadratic
    (noise of a few tenths of a mm is the size of how far the pad sinks in), and the pad pressed in until the
    pressure sums to the force. A flat face gets the whole face, a 2 cm cylinder across the pads a strip 11 mm
    wide (the simulator's contact surface: 10.9 mm). `reach_m`: the object, resting on the table, goes on
    down to this far along the approach between the pads, seen or not."""
    return _pressure(_on_the_pads(X_WG, points_W), width_m, force_n, sign, reach_m, stiffness_pa_per_m)


def _pressure(local: np.ndarray, width_m: float, force_n: float, sign: float, reach_m: float | None,
              stiffness_pa_per_m: float = PAD_STIFFNESS_PA_PER_M) -> PadPressure | None:
    """`pad_pressure` on the points across the pads' faces, in the grasp frame (`_on_the_pads`); compiled
    (`_pressure_compiled`: the planner checks every candidate's two pads), `_pressure_numpy` the reference."""
    found, cy, cz, lever, area = _pressure_compiled(
        np.ascontiguousarray(local, dtype=float), float(width_m), float(force_n), float(sign),
        np.nan if reach_m is None else float(reach_m), float(stiffness_pa_per_m))
    return PadPressure((cy, cz), lever, area) if found else None


@numba.njit(cache=True)
def _pressure_compiled(local, width_m, force_n, sign, reach_m, stiffness_pa_per_m):   # pragma: no cover (compiled)
    """`_pressure_numpy`'s stages in order: (found, centre y, centre z, lever, area)."""
    envelope = _facing_envelope(local, width_m, sign)
    if envelope is None:
        return False, 0.0, 0.0, 0.0, 0.0
    seen = _pressing_cells(envelope, reach_m)
    occupied = np.flatnonzero(np.isfinite(envelope.ravel()))
    nz = envelope.shape[1]
    cy = -FINGER_HALF_WIDTH_M + (occupied // nz + 0.5) * ENVELOPE_CELL_M
    cz = -PAD_HALF_DEPTH_M + (occupied % nz + 0.5) * ENVELOPE_CELL_M
    h = envelope.ravel()[occupied]
    py, pz, reach = _fine_surface(seen, cy, cz, h, _quadratic_fit(cy, cz, h))
    depth = _pressed_depths(reach, force_n / (stiffness_pa_per_m * PRESSURE_CELL_M ** 2))
    return (True, *_pressure_centre(depth, py, pz))


@numba.njit(cache=True)
def _facing_envelope(local, width_m, sign):   # pragma: no cover (compiled)
    """(ny, nz): each 2 mm cell's point nearest the pad within `SURFACE_BAND_M` of the nearest of all (-inf:
    none); None when no point is on the pad's side of its face."""
    ny = int(round(2 * FINGER_HALF_WIDTH_M / ENVELOPE_CELL_M))
    nz = int(round(2 * PAD_HALF_DEPTH_M / ENVELOPE_CELL_M))
    top = -np.inf
    for k in range(local.shape[0]):
        toward = sign * local[k, 0]
        if toward <= width_m / 2 and toward > top:
            top = toward
    if top == -np.inf:
        return None
    envelope = np.full((ny, nz), -np.inf)
    for k in range(local.shape[0]):
        toward = sign * local[k, 0]
        if toward <= width_m / 2 and toward >= top - SURFACE_BAND_M:
            iy = min(max(int(np.floor((local[k, 1] - -FINGER_HALF_WIDTH_M) / ENVELOPE_CELL_M)), 0), ny - 1)
            iz = min(max(int(np.floor((local[k, 2] - -PAD_HALF_DEPTH_M) / ENVELOPE_CELL_M)), 0), nz - 1)
            envelope[iy, iz] = max(envelope[iy, iz], toward)
    return envelope


@numba.njit(cache=True)
def _pressing_cells(envelope, reach_m):   # pragma: no cover (compiled)
    """The cells the pad presses: the seen ones, a cell between two seen ones (`_closed`), and below the
    lowest seen cell of a row down to `reach_m` (the table's reach; NaN: none)."""
    ny, nz = envelope.shape
    found = np.isfinite(envelope)
    seen = found.copy()
    for i in range(1, ny - 1):
        for j in range(nz):
            seen[i, j] |= found[i - 1, j] & found[i + 1, j]
    for i in range(ny):
        for j in range(1, nz - 1):
            seen[i, j] |= found[i, j - 1] & found[i, j + 1]
    if not np.isnan(reach_m):
        closed = seen.copy()
        for i in range(ny):
            last = -1
            for j in range(nz):
                if closed[i, j]:
                    last = j
            if last >= 0:
                for j in range(last, nz):
                    if -PAD_HALF_DEPTH_M + (j + 0.5) * ENVELOPE_CELL_M <= reach_m:
                        seen[i, j] = True
    return seen


@numba.njit(cache=True)
def _quadratic_fit(cy, cz, h):   # pragma: no cover (compiled)
    """`_quadratic`'s least-squares coefficients (6: a quadratic, 3: a plane, 0: too few samples: their top)."""
    n = len(h)
    terms = 6 if n >= 10 else 3 if n >= 4 else 0
    if not terms:
        return np.zeros(0)
    M = np.empty((n, terms))
    for k in range(n):
        M[k, 0], M[k, 1], M[k, 2] = 1.0, cy[k], cz[k]
        if terms == 6:
            M[k, 3], M[k, 4], M[k, 5] = cy[k] * cy[k], cy[k] * cz[k], cz[k] * cz[k]
    return np.linalg.lstsq(M, h, rcond=np.finfo(np.float64).eps * max(n, terms))[0]


@numba.njit(cache=True)
def _fine_surface(seen, cy, cz, h, coefficients):   # pragma: no cover (compiled)
    """The 1 mm cells under the pressing ones, (y, z, how far the surface reaches toward the pad), the fit's
    z clipped to the samples'."""
    ny, nz = seen.shape
    fine = int(round(ENVELOPE_CELL_M / PRESSURE_CELL_M))
    count = 0
    for i in range(ny * fine):
        for j in range(nz * fine):
            if seen[i // fine, j // fine]:
                count += 1
    py, pz, reach = np.empty(count), np.empty(count), np.empty(count)
    z_low, z_high, m = cz.min(), cz.max(), 0
    for i in range(ny * fine):
        for j in range(nz * fine):
            if seen[i // fine, j // fine]:
                y = -FINGER_HALF_WIDTH_M + (i + 0.5) * PRESSURE_CELL_M
                z = -PAD_HALF_DEPTH_M + (j + 0.5) * PRESSURE_CELL_M
                py[m], pz[m] = y, z
                z = min(max(z, z_low), z_high)
                if len(coefficients) == 0:
                    reach[m] = h.max()
                elif len(coefficients) == 3:
                    reach[m] = coefficients[0] + y * coefficients[1] + z * coefficients[2]
                else:
                    reach[m] = coefficients[0] + y * coefficients[1] + z * coefficients[2] + y * y * coefficients[3] \
                        + y * z * coefficients[4] + z * z * coefficients[5]
                m += 1
    return py, pz, reach


@numba.njit(cache=True)
def _pressed_depths(reach, total):   # pragma: no cover (compiled)
    """`_pressed_in`: the pad's face stops where the cells' depths sum to `total` (force over stiffness x area)."""
    count = len(reach)
    order = np.sort(reach)[::-1]
    running, k = 0.0, count - 1
    for j in range(count):
        running += order[j]
        below = order[j + 1] if j + 1 < count else -np.inf
        if running - (j + 1) * below >= total:
            k = j
            break
    face = (order[:k + 1].sum() - total) / (k + 1)
    depth = np.empty(count)
    for j in range(count):
        depth[j] = max(reach[j] - face, 0.0)
    return depth


@numba.njit(cache=True)
def _pressure_centre(depth, py, pz):   # pragma: no cover (compiled)
    """(centre y, centre z, the pressure-weighted mean distance from it, the area pressed)."""
    depth_sum = 0.0
    for j in range(len(depth)):
        depth_sum += depth[j]
    c0, c1, pressed = 0.0, 0.0, 0
    for j in range(len(depth)):
        c0 += depth[j] / depth_sum * py[j]
        c1 += depth[j] / depth_sum * pz[j]
        pressed += depth[j] > 0.0
    lever = 0.0
    for j in range(len(depth)):
        lever += depth[j] / depth_sum * np.hypot(py[j] - c0, pz[j] - c1)
    return c0, c1, lever, pressed * PRESSURE_CELL_M ** 2


def _pressure_numpy(local: np.ndarray, width_m: float, force_n: float, sign: float, reach_m: float | None,
              stiffness_pa_per_m: float = PAD_STIFFNESS_PA_PER_M) -> PadPressure | None:
    """`_pressure` in numpy (the reference the compiled one is held to)."""
    toward = sign * local[:, 0]
    on_face = toward <= width_m / 2
    if not on_face.any():
        return None
    near = on_face & (toward >= toward[on_face].max() - SURFACE_BAND_M)
    y, z, h = local[near, 1], local[near, 2], toward[near]
    ny, nz = int(round(2 * FINGER_HALF_WIDTH_M / ENVELOPE_CELL_M)), int(round(2 * PAD_HALF_DEPTH_M / ENVELOPE_CELL_M))
    cells = _cell_index(y, -FINGER_HALF_WIDTH_M, ENVELOPE_CELL_M, ny) * nz + \
        _cell_index(z, -PAD_HALF_DEPTH_M, ENVELOPE_CELL_M, nz)
    envelope = np.full(ny * nz, -np.inf)
    np.maximum.at(envelope, cells, h)
    seen = np.isfinite(envelope).reshape(ny, nz)
    seen = _closed(seen)
    if reach_m is not None:                              # down to the table below what is seen
        last = np.where(seen.any(axis=1), nz - 1 - np.argmax(seen[:, ::-1], axis=1), -1)
        z_cells = -PAD_HALF_DEPTH_M + (np.arange(nz) + 0.5) * ENVELOPE_CELL_M
        seen |= (last[:, None] >= 0) & (np.arange(nz)[None, :] >= last[:, None]) & (z_cells[None, :] <= reach_m)
    occupied = np.flatnonzero(np.isfinite(envelope))
    cy = -FINGER_HALF_WIDTH_M + (occupied // nz + 0.5) * ENVELOPE_CELL_M
    cz = -PAD_HALF_DEPTH_M + (occupied % nz + 0.5) * ENVELOPE_CELL_M
    surface = _quadratic(cy, cz, envelope[occupied])
    fine = int(round(ENVELOPE_CELL_M / PRESSURE_CELL_M))
    mask = np.repeat(np.repeat(seen, fine, axis=0), fine, axis=1)
    iy, iz = np.nonzero(mask)
    py = -FINGER_HALF_WIDTH_M + (iy + 0.5) * PRESSURE_CELL_M
    pz = -PAD_HALF_DEPTH_M + (iz + 0.5) * PRESSURE_CELL_M
    reach = surface(py, np.clip(pz, cz.min(), cz.max()))
    depth = _pressed_in(reach, force_n / (stiffness_pa_per_m * PRESSURE_CELL_M ** 2))
    weights = depth / depth.sum()
    centre = np.array([weights @ py, weights @ pz])
    lever = float(weights @ np.hypot(py - centre[0], pz - centre[1]))
    area = float(np.count_nonzero(depth) * PRESSURE_CELL_M ** 2)
    return PadPressure((float(centre[0]), float(centre[1])), lever, area)


def _closed(mask: np.ndarray) -> np.ndarray:
    """A cell between two seen ones along either axis counts as seen (the cloud's spacing leaves holes)."""
    filled = mask.copy()
    filled[1:-1, :] |= mask[:-2, :] & mask[2:, :]
    filled[:, 1:-1] |= mask[:, :-2] & mask[:, 2:]
    return filled


def _quadratic(y: np.ndarray, z: np.ndarray, h: np.ndarray):
    """The least-squares quadratic h(y, z) through the samples (a plane, or their top, with too few)."""
    if len(h) >= 10:
        terms = lambda a, b: np.column_stack([np.ones_like(a), a, b, a * a, a * b, b * b])
    elif len(h) >= 4:
        terms = lambda a, b: np.column_stack([np.ones_like(a), a, b])
    else:
        top = float(h.max())
        return lambda a, b: np.full(np.shape(a), top)
    coefficients = np.linalg.lstsq(terms(y, z), h, rcond=None)[0]
    return lambda a, b: terms(np.asarray(a, float), np.asarray(b, float)) @ coefficients


def _pressed_in(reach: np.ndarray, total: float) -> np.ndarray:
    """How far each cell is pressed in when the pad's face stops where the cells' depths sum to `total`
    (the force over the stiffness and a cell's area): the pad meets the farthest-reaching cells first."""
    order = np.sort(reach)[::-1]
    # With the face at a (between order[k] and order[k+1]), the k + 1 cells beyond it hold sum(order[:k+1]) - (k+1) a.
    sums = np.cumsum(order) - np.arange(1, len(order) + 1) * np.append(order[1:], -np.inf)
    k = int(np.searchsorted(sums, total))                  # the first k whose depths hold the total
    k = min(k, len(order) - 1)
    face = (np.sum(order[:k + 1]) - total) / (k + 1)
    return np.maximum(reach - face, 0.0)


def load_check(X_WG: np.ndarray, width_m: float, points_W: np.ndarray, table: TablePlane | None,
               weight_n: float, force_n: float, friction: float, com_W: np.ndarray | None = None,
               lift_accel_m_s2: float = LIFT_ACCEL_M_S2, gravity_W: np.ndarray = GRAVITY_DIRECTION_W,
               edge_tan: float = 0.0) -> LoadCheck:
    """The load check of one grasp on the object's (completed) cloud; `com_W` defaults to its centroid.
    `table`: an object resting on it, taken from above, reaches down to it between the pads, seen or not.
    `edge_tan`: a chord at the pads' side edges (`antipodal.edge_pairs`), the tan of its contacts' normals from
    the closing axis, signed along y: each pad's squeeze then pushes the object toward -y, which the contacts'
    friction must hold besides the load (a chord steeper than the friction cone slides out: tan a > mu)."""
    points_W = np.asarray(points_W, float).reshape(-1, 3)
    com = points_W.mean(axis=0) if com_W is None else np.asarray(com_W, float)
    local = _on_the_pads(X_WG, points_W)
    patches = pad_patches(local, width_m)
    if np.isnan(patches).any():                     # a pad on nothing: no hold at all
        return LoadCheck(np.inf, np.inf, np.inf, 0.0, (0.0, 0.0))
    reach_m = None
    if table is not None and -float(X_WG[:3, 2] @ table.normal) > 0.5:
        reach_m = float(table.height(X_WG[:3, 3])) / -float(X_WG[:3, 2] @ table.normal)
        patches[:, 1] = np.maximum(patches[:, 1], min(reach_m, PAD_HALF_DEPTH_M) - 0.001)
    force_n = max(force_n, 1e-9)
    pressures = [_pressure(local, width_m, force_n, sign, reach_m) for sign in (1.0, -1.0)]
    if any(p is None for p in pressures):
        return LoadCheck(np.inf, np.inf, np.inf, 0.0, (0.0, 0.0))
    heights = patches[:, 1] - patches[:, 0]
    lengths = np.maximum(patches[:, 3] - patches[:, 2], 0.005)   # a row of points still has some length
    in_band = np.maximum(0.0, patches[:, 1] - np.maximum(patches[:, 0], PAD_HALF_DEPTH_M - EDGE_BAND_M))
    levers = np.maximum(heights - 0.5 * in_band, 0.001)
    R = X_WG[:3, :3]
    f_W = weight_n * (1.0 + lift_accel_m_s2 / G_M_S2) * np.asarray(gravity_W, float)
    f_G = R.T @ f_W
    # The twist about the closing axis through the pads' pressure centres, the tilts about the grasp frame.
    centre_G = np.array([0.0, *np.mean([p.centre_m for p in pressures], axis=0)])
    tau_G = R.T @ cross3(com - X_WG[:3, 3], f_W)
    twist = float(R[:, 0] @ cross3(com - (X_WG[:3, 3] + R @ centre_G), f_W))
    radius = sum(max(p.torsion_m, 0.0005) for p in pressures)
    # A chord at the pads' edges: each pad's squeeze F meets a surface whose normal is at a from the closing
    # axis, F cos a of normal force and F sin a along it, toward -y; the friction the contacts hold is mu F cos a.
    cos_a = 1.0 / np.sqrt(1.0 + edge_tan ** 2)
    squeeze_y = -2.0 * force_n * edge_tan * cos_a
    slide = float(np.hypot(np.hypot(f_G[1] + squeeze_y, f_G[2]) / (2 * friction * force_n * cos_a),
                           twist / (friction * force_n * radius)))
    tilt = float(max(abs(tau_G[1]) / (force_n * levers.mean()), abs(tau_G[2]) / (force_n * lengths.mean())))
    engagement = float(np.clip(levers.min() / (2 * PAD_HALF_DEPTH_M), 0.0, 1.0))
    return LoadCheck(max(slide, tilt), slide, tilt, engagement, (float(heights.min()), float(lengths.min())))
