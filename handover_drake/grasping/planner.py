"""Human-aware grasp planning (paper, Algorithm 2) on the selected object's point cloud.

1. The object's cloud from the latched depth frame and its mask, cleaned, with
   normals; the unseen back completed by the class's fitted template when it fits
   (`shape_prior.py`, which also labels the parts in 3D), else by extrusion
   (`cloud.py`).
2. Antipodal candidates with collision checks against the scene cloud and the
   table (`antipodal.py`).
3. Preferences: holder robot: both contacts on the robot's part; holder human:
   the pads at least `human_clearance_m` (2 cm) and every other gripper point
   `human_body_clearance_m` (1 cm) from the person's part (when no grasp can, 1.2 cm
   and 0.6 cm, said in the result; when none can even then, a part all round the
   object such as a bowl's rim, last: the contacts and pad centres 1.2 cm off it,
   the fingers passing it untouched, with a third sample far from it);
   none: CoGrasp (`cograsp.py`) against predicted hands (`hands.py`), off the class's
   standard area when some grasp can be (or, the same way, where the pads hold it).
4. Reachability: closed-form UR5e IK within the joint limits along a straight line
   from a pre-grasp `pregrasp_m` back along the approach to the grasp, on one branch
   (the one nearest the observation pose first), its joint route from that pose clear of
   the arm itself; the fingers opened as wide as the neighbours and the object itself allow on the way down,
   the table cleared. The best feasible grasp wins.

`plan_grasp` runs these as named stages that pass values: the object's cloud and its completion
(`object_cloud`), the scene around it (`scene_around`), the preference region (`preference_region`),
sampling (`sample`), ranking per setting (`rank`), reachability (`reachable`, `grasping/reachability.py`)
and the tiered search over the preference tiers (`tiered_search`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from handover_drake.grasping.antipodal import (
    FINGER_OUTSIDE_MARGIN_M,
    MAX_WIDTH_M,
    WIDTH_MARGIN_M,
    GraspCandidate,
    collides_many,
    gripper_boxes,
    narrowest_antipodal_width,
    sample_grasps,
)
from handover_drake.grasping.cloud import ObjectCloud, clean_cloud, complete_by_extrusion, masked_points
from handover_drake.grasping.cograsp import cograsp_scores, gripper_points, hand_points, pad_points
from handover_drake.grasping.grasp_quality import LIFT_ACCEL_M_S2, LoadCheck, load_check
from handover_drake.grasping.grip_force import MAX_PAD_PRESSURE_PA, grip_force, hull_weight_n, twist_ratio
from handover_drake.grasping.hands import predict_hands
from handover_drake.grasping.point_grid import PointGrid, boxes_hit
from handover_drake.grasping.reachability import (  # noqa: F401  (re-exported: the planner's reach)
    GRASP_FRAME_IN_TOOL0_M, X_tool0_G, free_route_turn, reach, straight_approach)
from handover_drake.grasping.shape_prior import ShapePrior, fit_shape_prior, instance_from_mask
from handover_drake.gripper import FORCE_LIMIT_N, PREGRASP_M
from handover_drake.messages import Grasp, GraspResult, Obstacle, Selection
from handover_drake.models.catalog import load_catalog
from handover_drake.perception.segmentation import Segmentation, TablePlane

if TYPE_CHECKING:      # scipy is imported where it is used: not at start-up, before the first request
    from scipy.spatial import cKDTree

FLAT_M = 0.03                       # objects lower than this are completed by extrusion
SWEEP_DEPTH_M = 0.006               # a pad's sweep holds none of the object deeper than this (`closes_onto_contacts`, opt-in)
# The arm's own spheres at the pre-grasp and the grasp at least this far from the scene's obstacle spheres (the
# ones the controller keeps them off, `scene_obstacles`), or the grasp ranks with those whose fingers meet a
# neighbour. The controller's object avoidance (`rmp.policy`: 3 m/s2 at contact, falling as exp(-d / 2 cm), within
# 5 cm) against its goal attractor (8 m/s2 softened over 4 cm: about 290 m/s2 per metre near the goal) holds a
# wrist sphere 1 cm off a neighbour about 2 cm short of its goal, 2 cm off about 7 mm, 3 cm off 2 mm (one pair);
# the supervisor closes from 18 mm short along the approach but only 6 mm across it. The gripper's spheres are
# not counted: the planner checks the gripper's boxes against the scene cloud itself, and the controller lets
# them by the objects next to their place at the goal.
ARM_CLEARANCE_M = 0.03
NARROW_SHARE = 0.05                 # "wider than the stroke": unless this share of the object is narrower


@dataclass(frozen=True)
class PlannerConfig:
    """How the planner searches; the robot's base and reference pose for reachability. Frozen: a change is
    `dataclasses.replace`; its collaborators (`accept_q`, `presentable`) come in at construction."""

    X_W_base: np.ndarray                  # UR's `base` frame (DH frame 0) in W
    q_reference: np.ndarray               # the observation pose: IK picks the solution nearest it
    samples: int = 90
    approaches: int = 8
    human_clearance_m: float = 0.02       # the pads (where the robot holds it) from the person's part
    human_body_clearance_m: float = 0.01  # the rest of the gripper from the person's part
    human_min_clearance_m: float = 0.012  # when no grasp keeps those: the smallest margins accepted
    human_min_body_clearance_m: float = 0.006
    human_hold_clearance_m: float = 0.012  # when no grasp keeps even those (a bowl held by its rim): the two
    human_hold_body_clearance_m: float = 0.001  # contacts and pad centres this far, the gripper not touching it
    standard_clearance_m: float = 0.01     # with no preference stated: off the class's standard grasp area
    contact_tolerance_m: float = 0.008
    hands: int = 6
    pregrasp_m: float = PREGRASP_M
    max_ik_checks: int = 80
    runners_up: int = 9                   # alternatives the supervisor tries when an approach is blocked
    min_alternatives: int = 3             # fewer feasible grasps than this: more from another sample
    travel_cost_per_rad: float = 0.25     # score lost per radian of joint travel from q_reference to the grasp
    region_seeds: bool = False            # first contacts sampled where the preference leaves the robot
                                          # (Algorithm 2's region): Table 5 +2 points, Table 6 -15 (measured)
    region_fallback: bool = True          # ... only when the plain sample leaves no feasible grasp
    max_pad_pressure_pa: float = MAX_PAD_PRESSURE_PA  # the grip force on a thin plate: this over the patch
    seed: int = 0
    accept_q: object = None               # Q (k, 6) -> (k,) bool, e.g. the arm model's self-collision check
    presentable: object = None            # (X_WG, q, p_W_person_part) -> bool: the hand-over pose is reached
                                          # from the grasp without the arm turning over (supervision)
    approach_margin_m: float = 0.0        # the gripper's boxes may grow by this along the approach
    finger_outside_margin_m: float = FINGER_OUTSIDE_MARGIN_M  # the fingers' outer faces this much further out
                                          # against the scene (the side of a neighbour the camera does not
                                          # see); when no grasp keeps it, planned again without
    opening_margins_m: tuple[float, ...] = (0.03, 0.02)  # the fingers approach fully open or, where that
                                          # meets a neighbour, opened to the grasp's width plus one of these
    open_fingers_at_grasp: bool = True    # the open fingers must clear the scene down to the grasp, too
                                          # (with only the full stroke: e2e 40 -> 37 of the first 52)
    # The pads close onto their contacts first (`closes_onto_contacts`; e.g. SWEEP_DEPTH_M). Off by default:
    # it held a drill and a fish can more in Table 6 (tuning, exploration) but lost one e2e episode a range.
    sweep_depth_m: float | None = None
    arm_gaps: object = None               # (Q (k, 6), centres (K, 3), radii (K,)) -> (k,) the arm's own spheres'
                                          # smallest gap to the obstacle spheres (`ArmModel.obstacle_gaps_many`)
    arm_clearance_m: float = ARM_CLEARANCE_M   # ... at least this at the pre-grasp and the grasp, first
    grip_force_limit_n: float = FORCE_LIMIT_N   # each pad's squeeze at most (the scenario's gripper)
    density_kg_m3: float = 1000.0         # the object's weight guessed from its cloud's hull: the catalog's
                                          # classes weigh 250-3500 kg/m3 of their meshes (median 800)
    pad_friction: float = 0.8             # the friction the pads are counted on (the antipodal cone's)
    max_twist_ratio: float = 1.0          # a grasp whose weight twists it harder than the pads resist
                                          # (`grip_force.twist_ratio`) ranks after those that hold
    small_part_fraction: float = 0.01     # parts whose box is under this of the object's: a stem, a trigger
                                          # (the catalog's next smallest are 1.7%: a lemon's tip, a cap)
    small_part_penalty: float = 10.0      # score lost by a grasp with a contact on one (0: none lost)
    load_check: bool = True               # grasps whose pads resist the object's load (`grasp_quality`) are
                                          # tried first and rank before those that do not
    max_load_ratio: float = 1.0           # ... the load over what the pads resist, at most
    engagement_weight: float = 0.25       # score gained by a grasp whose object fills the pads' depth
    min_engagement: float = 0.2           # ... a grasp filling less of it than this ranks with those that do not
                                          # hold: pinched in the pads' last few mm, it turns or slides out
                                          # (Table 6 tuning seeds, no part: 41 -> 42 of 45; 0 = any)
    chords: bool = False                  # an object wider than the stroke: chords at the pads' side edges too
                                          # (`antipodal.edge_pairs`), and those whose pads hold it go before its
                                          # other grasps (a fish can's rim, pinched in the pads' last 4 mm, was
                                          # lost one try in six; across a chord its whole side is in the pads).
                                          # Opt-in (`planner.chords`): e2e gained nothing on either seed range
    lift_accel_m_s2: float = LIFT_ACCEL_M_S2  # the lift's upward acceleration the load check sizes for
    backend: str = "antipodal"            # the candidates: antipodal pairs, or "contact_graspnet" (the network)
    catalog: object = None                # the classes the robot knows (templates, parts); None: the shipped ones


@dataclass(frozen=True)
class _Found:
    """What a search over the preference tiers of one stage found."""

    feasible: list                # the best feasible grasps of the winning tier, best first; [] if none
    kept: int = 0                 # how many candidates the winning tier kept
    note: str = ""                # its note on relaxed margins
    stage: int = 0
    blocked: int = 0              # candidates blocked on the approach, over every tier tried
    kept_any: bool = False        # whether any tier tried kept a candidate


def _combined(before: _Found, tried: list[_Found]) -> _Found:
    """The first of `tried` with a feasible grasp (or nothing), counting what all of them and `before` met."""
    won = next((f for f in tried if f.feasible), _Found([]))
    return replace(won, blocked=before.blocked + sum(f.blocked for f in tried),
                   kept_any=before.kept_any or any(f.kept_any for f in tried))


def cell_keys(points: np.ndarray, cell_m: float) -> np.ndarray:
    """Each point's voxel as one integer, in the voxels' lexicographic (x, y, z) order: `np.unique` of these
    is `np.unique(axis=0)` of the voxel indices, which sorts rows as records (20 ms for a frame's points)."""
    cells = np.floor(points / cell_m).astype(np.int64)
    if not len(cells):
        return np.zeros(0, np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    return (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]


def voxel_points(points: np.ndarray, cell_m: float) -> np.ndarray:
    """One point per occupied voxel (the first): a cheap, deterministic downsampling."""
    _, first = np.unique(cell_keys(points, cell_m), return_index=True)
    return points[np.sort(first)]


def standard_area(selection: Selection, points_W: np.ndarray, table: TablePlane,
                  catalog=None) -> np.ndarray | None:
    """The image mask of where people usually hold the selected class (its standard part), if found
    (`catalog`: the classes the robot knows; default the shipped ones)."""
    from handover_drake.perception.parts import locate_part

    cls = (catalog or load_catalog()).classes.get(selection.object_label or "")
    if cls is None:
        return None
    region = locate_part(instance_from_mask(points_W, selection.object_mask, table), table, cls.name,
                         cls.standard_part, catalog=catalog)
    return region.mask


def _clearances(tree: cKDTree, candidates: list[GraspCandidate], up_to_m: float = 0.05,
                pads_only: bool = False) -> np.ndarray:
    """Each candidate's smallest distance from its gripper surface (or its pads) to the tree's points,
    capped at `up_to_m`."""
    points = pad_points if pads_only else gripper_points
    clouds = [points(c.X_WG, c.width_m) for c in candidates]
    distances = np.minimum(tree.query(np.vstack(clouds), distance_upper_bound=up_to_m)[0], up_to_m)
    starts = np.cumsum([0] + [len(c) for c in clouds[:-1]])
    return np.minimum.reduceat(distances, starts)


def hold_points(candidates) -> np.ndarray:
    """Where each grasp (`GraspCandidate` or `Grasp`) holds the object: its two contacts and its two pad
    centres (n x 4 x 3, W); what the evaluation judges a part by."""
    if not candidates:
        return np.zeros((0, 4, 3))
    p1 = np.array([c.contact_W for c in candidates])
    p2 = p1 + np.array([c.baseline_W * (c.width_m - 0.004) for c in candidates])
    x = np.array([c.X_WG[:3, 0] * (0.5 * c.width_m) for c in candidates])
    centre = np.array([c.X_WG[:3, 3] for c in candidates])
    return np.stack([p1, p2, centre + x, centre - x], axis=1)


def small_parts(cls, fraction: float, exempt: str | None = None) -> list[str]:
    """The class's parts whose box is under `fraction` of the object's (a stem, a trigger), but `exempt`."""
    if cls is None:
        return []
    whole = float(np.prod(np.asarray(cls.aabb_max) - np.asarray(cls.aabb_min)))
    return [name for name, info in cls.parts.items() if name != exempt
            and np.prod(np.asarray(info.aabb_max) - np.asarray(info.aabb_min)) < fraction * whole]


def _hold_clearances(tree: cKDTree, candidates: list[GraspCandidate]) -> np.ndarray:
    """Each candidate's smallest distance from where it holds the object (`hold_points`) to the tree."""
    points = hold_points(candidates)
    return tree.query(points.reshape(-1, 3))[0].reshape(len(candidates), 4).min(axis=1)


def extrude_to_table(points: np.ndarray, table: TablePlane, step_m: float = 0.01) -> np.ndarray:
    """Each point and copies of it every `step_m` straight down to the table (a column per seen point)."""
    heights = table.height(points)
    counts = np.maximum(np.floor(heights / step_m).astype(int), 0)
    index = np.repeat(np.arange(len(points)), counts + 1)
    offsets = np.concatenate([np.arange(c + 1) for c in counts]) * step_m if len(points) else np.zeros(0)
    return points[index] - offsets[:, None] * table.normal


def scene_obstacles(selection: Selection, points_W: np.ndarray, table: TablePlane, cell_m: float = 0.04,
                    min_points: int = 8) -> tuple[Obstacle, ...]:
    """Everything on the table but the selected object, as spheres (one per occupied cell), for the motion."""
    mask = selection.object_mask[::2, ::2]
    keep = np.all(np.isfinite(points_W[::2, ::2]), axis=-1) & ~mask
    points = points_W[::2, ::2][keep]
    points = points[table.height(points) > 0.01]
    if not len(points):
        return ()
    _, cell_of, counts = np.unique(cell_keys(points, cell_m), return_inverse=True, return_counts=True)
    by_cell = points[np.argsort(cell_of, kind="stable")]       # each cell's points together, in their order
    starts = np.concatenate([[0], np.cumsum(counts)])
    spheres = []
    for k in np.flatnonzero(counts >= min_points):
        members = by_cell[starts[k]:starts[k + 1]]
        centre = members.mean(axis=0)
        radius = float(np.linalg.norm(members - centre, axis=1).max())
        spheres.append(Obstacle(centre, radius, "object", f"scene cell {k}"))
    return tuple(spheres)


def down_cloud(neighbours: np.ndarray, cloud: ObjectCloud) -> np.ndarray:
    """What the open fingers must clear on their last few centimetres down to the grasp: the neighbours
    (extruded to the table) and the object's own completed cloud. A finger that lands on the object itself
    stops there as surely as on a neighbour: a mug's rim taken at 45 degrees with the fingers 85 mm apart put
    the inner finger on the far wall (Table 6 exploration, mug 55820: blocked, pushed, then closed on nothing
    five times; opened 4 cm it is held)."""
    return np.vstack([np.asarray(neighbours, float).reshape(-1, 3), cloud.points])


def closes_onto_contacts(candidate: GraspCandidate, opening_m: float, own: PointGrid | None,
                         depth_m: float = SWEEP_DEPTH_M) -> bool:
    """Whether each pad, closing from `opening_m` to the grasp's width, meets the object at its planned contact
    first: no point of the object's own completed cloud lies in its face's sweep (the finger's width and length,
    from `depth_m` past the grasp's pad face out to where the face starts). A point there is where the finger
    stops instead: a drill taken by the handle where it meets the body closed to 40 mm on a 24 mm grasp, its
    pad held only at the tips, and turned on the lift (Table 6 exploration, 55821); a tilted finger's tip on a
    fish can's rim (tuning 50001, pinched at the tips). Points within `depth_m` of the face are the contact's
    own surface and the completion's scatter (p95 2-3 mm against the true mesh)."""
    if own is None or not own.n:
        return True
    half = candidate.width_m / 2
    outer = max(opening_m / 2, half + depth_m)
    _, finger_y, finger_z = gripper_boxes(candidate.width_m)[0]          # the +x finger's width and length
    lows = np.array([[half + depth_m, finger_y[0], finger_z[0]], [-outer, finger_y[0], finger_z[0]]])
    highs = np.array([[outer, finger_y[1], finger_z[1]], [-half - depth_m, finger_y[1], finger_z[1]]])
    X = candidate.X_WG
    return not bool(boxes_hit(own, X[None, :3, :3], X[None, :3, 3], lows, highs, 0)[0])


def approach_openings(candidate: GraspCandidate, config: PlannerConfig) -> list[float]:
    """The openings the fingers may approach with, widest first: the full stroke, then the grasp's width
    plus each of `opening_margins_m` (narrower than the stroke only)."""
    narrower = [candidate.width_m + margin for margin in config.opening_margins_m
                if candidate.width_m + margin < MAX_WIDTH_M]
    return [MAX_WIDTH_M, *sorted(narrower, reverse=True)]


def approach_opening(candidate: GraspCandidate, scene: PointGrid, below: PointGrid | None,
                     table: TablePlane, config: PlannerConfig) -> tuple[float | None, bool]:
    """(opening, clear down to the grasp): the widest opening (`approach_openings`) with which the
    gripper, grown by `approach_margin_m` (the arm follows the line only so closely), clears the scene
    along the approach from the pre-grasp in and, when `open_fingers_at_grasp`, what lies below
    (`below`: the neighbours and the object itself, `down_cloud`) still open down to the grasp (the
    fingers close only there). When no opening clears what lies below down to the grasp, the
    narrowest that clears the approach, and False (such a grasp ranks after the others). (None, False)
    if none clears the approach, or if the gripper fully open comes within 1 cm of the table on it (the
    controller keeps its spheres for the fingers off the table, and they start fully open)."""
    line = np.repeat(candidate.X_WG[None], 4, axis=0)
    line[:, :3, 3] -= np.outer(config.pregrasp_m * np.array([1.0, 0.75, 0.5, 0.3]), candidate.approach_W)
    if np.any(collides_many(line, MAX_WIDTH_M, None, table.normal, table.offset, 0.01,
                            inflate_m=config.approach_margin_m)):
        return None, False
    down = np.repeat(candidate.X_WG[None], 2, axis=0)
    down[0, :3, 3] -= 0.015 * candidate.approach_W
    passed = None
    for opening in approach_openings(candidate, config):
        if np.any(collides_many(line, opening, scene, None, 0.0, inflate_m=config.approach_margin_m,
                                outside_m=config.finger_outside_margin_m)):
            continue
        passed = float(opening)
        if (not config.open_fingers_at_grasp or below is None
                or not np.any(collides_many(down, opening, below, None, 0.0,
                                            outside_m=config.finger_outside_margin_m))):
            return passed, True
    return passed, False


def _to_grasp(candidate: GraspCandidate, score: float, q: np.ndarray | None, force_n: float | None,
              opening_m: float | None, twist: float | None = None, load: LoadCheck | None = None,
              arm_gap_m: float | None = None) -> Grasp:
    return Grasp(candidate.X_WG, candidate.width_m, candidate.contact_W, candidate.approach_W, candidate.baseline_W,
                 float(score), q, force_n, opening_m, twist, None if load is None else load.utilisation,
                 None if load is None else load.engagement, arm_gap_m)




# --- the stages of plan_grasp ------------------------------------------------------------------------

@dataclass(frozen=True)
class Preference:
    """Stage 2: what the person's words leave to the robot, on the object's cloud."""

    setting: str                           # "robot part", "human part" or "none"
    part: str | None = None
    part_points: np.ndarray | None = None  # the stated part's points (W): the template's, or the seen ones
    by_prior: bool = False                 # the part located on the fitted template (seen or not)
    region: np.ndarray | None = None       # setting none: the cloud points where people usually hold it
    enforced: bool = False                 # ... kept free when some grasp can (not when it is the body)
    cls: object = None                     # the catalog class (None: unknown)


@dataclass(frozen=True)
class Tier:
    """Which candidates a preference tier keeps, its note on relaxed margins, and its stage: 0 the
    preference as stated; 1 where the pads hold it keeps off a part all round the object; 2 anything."""

    keep: np.ndarray
    note: str = ""
    stage: int = 0


@dataclass(frozen=True)
class Ranking:
    """Stage 4: each candidate's score, the tiers to search in order, why none is kept, the person's point."""

    scores: np.ndarray
    tiers: tuple[Tier, ...]
    reason_none: str
    person_point: np.ndarray | None
    holds: np.ndarray | None = None        # per candidate: its pads resist the object's load (None: unchecked)
    first: np.ndarray | None = None        # ... and of those, the ones tried first (`chords`)


@dataclass
class _Problem:
    """What the stages after sampling share: the object, the scene, the preference and the sampler."""

    selection: Selection
    config: PlannerConfig
    points_W: np.ndarray                   # the frame's points (H x W x 3)
    table: TablePlane
    cloud: ObjectCloud
    prior: ShapePrior | None
    preference: Preference
    scene: np.ndarray                      # the scene cloud for collision checks (the object's unseen side in)
    neighbours: np.ndarray                 # the other objects, extruded to the table
    rng: np.random.Generator
    grasp_scorer: object = None
    hands: tuple[np.ndarray, ...] = ()
    standard_tree: cKDTree | None = None
    scene_grid: PointGrid | None = None
    below_grid: PointGrid | None = None      # what the open fingers must clear down to the grasp (`down_cloud`)
    own_grid: PointGrid | None = None        # the object's own completed cloud (`closes_onto_contacts`)
    obstacles: tuple = ()                    # the rest of the scene as the controller's spheres (`scene_obstacles`)
    weight_n: float = 0.0
    # Per candidate (by identity, the candidate kept beside its answer): its squeeze and load check, which
    # every ranking of a growing sample and the reach stage ask for again; the same inputs, the same answer.
    forces: dict = field(default_factory=dict)
    loads: dict = field(default_factory=dict)


def object_cloud(selection: Selection, points_W: np.ndarray, camera_W: np.ndarray, table: TablePlane,
                 completion=None, catalog=None) -> tuple[ObjectCloud, ShapePrior | None] | None:
    """Stage 1: the object's cleaned cloud with normals, completed by the class's fitted template (objects
    taller than `FLAT_M`), by extrusion (flat ones), or by `completion`; and the fitted template (or None).
    None when the mask holds too few depth points."""
    visible = masked_points(points_W, selection.object_mask)
    if len(visible) < 30:
        return None
    points, normals = clean_cloud(visible, camera_W)
    if completion is not None:
        return completion(points, normals, camera_W), None
    prior = fit_shape_prior(selection.object_label or selection.shape_class, points_W, selection.object_mask, table,
                            selection.object_fit, catalog, shape_only=selection.object_label is None)
    # Flat objects are prisms seen from above: extrusion is exact for them. Taller ones overhang
    # (a drill's barrel, a bowl's wall) and take the template's hidden surfaces.
    if prior is not None and prior.height_m > FLAT_M:
        return prior.complete(points, normals, table), prior
    return complete_by_extrusion(points, normals, table), prior


def scene_around(selection: Selection, points_W: np.ndarray, table: TablePlane, cloud: ObjectCloud,
                 prior: ShapePrior | None) -> tuple[np.ndarray, np.ndarray]:
    """(scene, neighbours): the cloud the gripper is checked against within 20 cm of the object, and the
    other objects in it. The camera looks down: what it sees of the neighbours is their tops, so everything
    under a seen point, down to the table, is taken as solid (2.5D) and the gripper's housing cannot sweep
    through a neighbour's unseen side. The table itself is checked as a plane."""
    step = (slice(None, None, 2), slice(None, None, 2))
    valid = np.all(np.isfinite(points_W[step]), axis=-1)
    if prior is not None:
        valid &= ~selection.object_mask[step]                 # the object itself: its completed cloud below
    frame_points = points_W[step][valid]
    near = frame_points[(np.linalg.norm(frame_points - cloud.points.mean(axis=0), axis=1) < 0.2)
                        & (table.height(frame_points) > 0.003)]
    own = cloud.points if prior is not None else cloud.points[~cloud.observed]
    neighbours = extrude_to_table(voxel_points(near, 0.005), table)
    return voxel_points(np.vstack([neighbours, own]), 0.005), neighbours


def preference_region(selection: Selection, points_W: np.ndarray, table: TablePlane, cloud: ObjectCloud,
                      prior: ShapePrior | None, config: PlannerConfig,
                      standard_part_mask: np.ndarray | None = None) -> Preference:
    """Stage 2: the setting, the stated part's points (labelled on the fitted template when it knows the
    part, else from the part's mask), and with no part stated where people usually hold the class."""
    from scipy.spatial import cKDTree
    setting, part_points = "none", None
    if selection.part_mask is not None and selection.part_mask.any() and selection.holder is not None:
        setting = "robot part" if selection.holder == "robot" else "human part"
        part_points = masked_points(points_W, selection.part_mask & selection.object_mask)
    by_prior = prior is not None and selection.part in prior.parts
    if by_prior:
        part_points = prior.part_points(selection.part)         # seen or not: the template knows where it is
    region = None
    cls = (config.catalog or load_catalog()).classes.get(selection.object_label or "")
    if setting == "none":
        if standard_part_mask is None and prior is not None and cls is not None:
            region = prior.on_part(cloud.points, cls.standard_part)
        else:
            if standard_part_mask is None:
                standard_part_mask = standard_area(selection, points_W, table, config.catalog)
            if standard_part_mask is not None and standard_part_mask.any():
                standard = masked_points(points_W, standard_part_mask & selection.object_mask)
                if len(standard):
                    region = cKDTree(standard).query(cloud.points)[0] <= config.contact_tolerance_m
    enforced = region is not None and region.any() and (cls is None or cls.standard_part != "body")
    return Preference(setting, selection.part, part_points, by_prior, region, bool(enforced), cls)


def allowed_region(problem: _Problem) -> np.ndarray | None:
    """The cloud points the preference leaves to the robot (Algorithm 2 feeds them to the grasp network);
    None: no preference."""
    from scipy.spatial import cKDTree
    pref, cloud, config = problem.preference, problem.cloud, problem.config
    if pref.setting == "robot part" and len(pref.part_points):
        if pref.by_prior:
            return problem.prior.on_part(cloud.points, pref.part)
        flat = problem.table.flatten
        return cKDTree(flat(pref.part_points)).query(flat(cloud.points))[0] <= config.contact_tolerance_m
    if pref.setting == "human part" and len(pref.part_points):
        return cKDTree(pref.part_points).query(cloud.points)[0] >= config.human_min_clearance_m
    return ~pref.region if pref.enforced else None


def far_from_part(problem: _Problem) -> np.ndarray | None:
    """The cloud points at least `human_clearance_m` from the person's part (or the standard area)."""
    from scipy.spatial import cKDTree
    pref, cloud = problem.preference, problem.cloud
    part = pref.part_points if pref.setting == "human part" else cloud.points[pref.region] if pref.enforced else None
    if part is None or not len(part):
        return None
    return cKDTree(part).query(cloud.points)[0] >= problem.config.human_clearance_m


def sample(problem: _Problem, seeds: np.ndarray | None) -> list[GraspCandidate]:
    """Stage 3: antipodal candidates on the cloud, first contacts from `seeds` (None: anywhere)."""
    c, t = problem.config, problem.table
    if c.backend == "contact_graspnet":
        from handover_drake.grasping.contact_graspnet import network_candidates, scene_grasps
        contacts = None if seeds is None or not seeds.any() else problem.cloud.points[seeds]
        return network_candidates(scene_grasps(problem.points_W, c.seed), problem.cloud.points, problem.scene,
                                  t.normal, t.offset, contact_points=contacts)
    return sample_grasps(problem.cloud.points, problem.cloud.normals, problem.scene, t.normal, t.offset,
                         problem.rng, samples=c.samples, approaches=c.approaches, seeds=seeds,
                         outside_m=c.finger_outside_margin_m, chords=c.chords)


def first_sample(problem: _Problem) -> list[GraspCandidate]:
    """The plain sample; when every pair of it collides (a small clamp lying against a mug, its own other
    arm under a finger), a second one, every first contact where the preference leaves the robot."""
    config = problem.config
    candidates = sample(problem, allowed_region(problem) if config.region_seeds else None)
    if not candidates and config.region_fallback and not config.region_seeds:
        allowed = allowed_region(problem)
        if allowed is not None and allowed.any():
            candidates = sample(problem, allowed)
    return candidates


def _rank_robot_part(problem: _Problem, candidates: list[GraspCandidate], scores: np.ndarray) -> Ranking:
    """Both contacts on the robot's part, deep inside it beating its edge (the part's outline is an estimate)."""
    from scipy.spatial import cKDTree
    pref, prior, selection = problem.preference, problem.prior, problem.selection
    held = hold_points(candidates)
    near_side, far_side = held[:, 0], held[:, 1]
    centres = np.array([c.X_WG[:3, 3] for c in candidates])
    if pref.by_prior:
        keep = prior.on_part(near_side, pref.part) & prior.on_part(far_side, pref.part)
        others = prior.points_W[prior.part_index != prior.parts.index(pref.part)]
        depth_in_part = cKDTree(others).query(centres)[0] if len(others) else np.full(len(centres), 0.02)
    else:
        # Part membership seen from above (completed walls lie under the part's outline).
        flat, tolerance = problem.table.flatten, problem.config.contact_tolerance_m
        tree = cKDTree(flat(pref.part_points))
        keep = (tree.query(flat(near_side))[0] <= tolerance) & (tree.query(flat(far_side))[0] <= tolerance)
        others = masked_points(problem.points_W, selection.object_mask & ~selection.part_mask)
        depth_in_part = cKDTree(flat(others)).query(flat(centres))[0] if len(others) \
            else np.full(len(centres), 0.02)
    return Ranking(scores + np.minimum(depth_in_part / 0.02, 1.0), (Tier(keep),),
                   "no grasp with both fingers on the robot's part", others.mean(axis=0) if len(others) else None)


def _rank_human_part(problem: _Problem, candidates: list[GraspCandidate], scores: np.ndarray) -> Ranking:
    """The pads and the rest of the gripper kept off the person's part (smaller margins when no grasp
    keeps the full ones, said in the result), farther from it scoring higher."""
    from scipy.spatial import cKDTree
    c, part_points = problem.config, problem.preference.part_points
    tree = cKDTree(part_points)
    clearance = _clearances(tree, candidates, pads_only=True)
    body = _clearances(tree, candidates)
    keep = (clearance >= c.human_clearance_m) & (body >= c.human_body_clearance_m)
    if keep.any():
        tiers = [Tier(keep)]
    else:
        # A small object (a clamp's short jaws) leaves no room for the full margin: the smaller one, said in
        # the result, rather than no handover.
        keep = (clearance >= c.human_min_clearance_m) & (body >= c.human_min_body_clearance_m)
        tiers = [Tier(keep, f"; margin relaxed: the pads keep {c.human_min_clearance_m * 100:.1f} cm off the "
                            f"person's part (no grasp keeps {c.human_clearance_m * 100:.0f} cm)")]
    # A part all round the object (a bowl's rim): the fingers cannot reach the rest without passing it.
    # Last: where the pads hold it keeps off the part; the fingers may pass it, not touch it.
    hold = (_hold_clearances(tree, candidates) >= c.human_hold_clearance_m) & (body >= c.human_hold_body_clearance_m)
    tiers.append(Tier(hold, f"; margin relaxed: the pads hold it {c.human_hold_clearance_m * 100:.1f} cm off the "
                            f"person's part, the fingers pass it {c.human_hold_body_clearance_m * 100:.1f} cm away", 1))
    reason = (f"no grasp keeps its pads {c.human_min_clearance_m * 100:.1f} cm and the gripper "
              f"{c.human_min_body_clearance_m * 100:.1f} cm off the person's part")
    return Ranking(scores + np.minimum(clearance / 0.05, 1.0), tuple(tiers), reason, part_points.mean(axis=0))


def _rank_none(problem: _Problem, candidates: list[GraspCandidate], scores: np.ndarray) -> Ranking:
    """No part stated: CoGrasp against the predicted hands (quality breaks near ties), off where people
    usually hold the class when some grasp can leave it free (unless that is the body: an apple's)."""
    c, hands, region = problem.config, problem.hands, problem.preference.region
    co = cograsp_scores([gripper_points(g.X_WG, g.width_m) for g in candidates],
                        np.array([g.approach_W for g in candidates]),
                        [hand_points(X) for X in hands], np.array([X[:3, 2] for X in hands]))
    everything = np.ones(len(candidates), bool)
    tiers = [Tier(everything)]
    if problem.standard_tree is not None:
        standard = _clearances(problem.standard_tree, candidates)
        clear = standard >= c.standard_clearance_m
        if clear.any():
            tiers = [Tier(clear)]
        else:
            # All round the object (a bowl's rim): where the pads hold it, at least; anything last.
            hold = (_hold_clearances(problem.standard_tree, candidates) >= c.human_hold_clearance_m) \
                & (standard >= c.human_hold_body_clearance_m)
            note = (f"; where people hold it is kept {c.human_hold_clearance_m * 100:.1f} cm from where "
                    f"the pads hold it, the fingers pass it")
            tiers = [Tier(hold, note, 1), Tier(everything, "", 2)]
    person_point = problem.cloud.points[region].mean(axis=0) if region is not None and region.any() else \
        (hands[0][:3, 3] if hands else None)
    return Ranking(co["C"] + 0.5 * scores, tuple(tiers), "no grasp", person_point)


def small_part_penalty(problem: _Problem, candidates: list[GraspCandidate]) -> np.ndarray:
    """Score lost per candidate with a contact on a part under `small_part_fraction` of the object's box:
    a stem or a trigger is no place to hold an object by (the pads squeeze a 5 mm apple stem out, and the
    apple with it), unless the person asked the robot to hold that part. The fitted template says where."""
    c, pref, prior = problem.config, problem.preference, problem.prior
    penalty = np.zeros(len(candidates))
    if prior is None or not c.small_part_penalty:
        return penalty
    small = small_parts(pref.cls, c.small_part_fraction, pref.part if pref.setting == "robot part" else None)
    if not small:
        return penalty
    held = hold_points(candidates)[:, :2].reshape(-1, 3)
    on_small = np.zeros(len(held), bool)
    for part in small:
        if part in prior.parts:
            on_small |= prior.on_part(held, part)
    return c.small_part_penalty * on_small.reshape(-1, 2).any(axis=1)


RANKERS = {"robot part": _rank_robot_part, "human part": _rank_human_part, "none": _rank_none}


def rank(problem: _Problem, candidates: list[GraspCandidate]) -> Ranking:
    """Stage 4: the setting's scores and tiers, small parts penalised. Tiers are tried in order for a
    feasible grasp, stage by stage: 0 on the first sample and with the second; 1 (where the pads hold it,
    for a part all round the object) then, and with a third sample far from the part; 2 (anything) last."""
    base = np.array([c.quality for c in candidates]) if problem.grasp_scorer is None \
        else np.asarray(problem.grasp_scorer(candidates, problem.cloud.points), float)
    ranking = RANKERS[problem.preference.setting](problem, candidates, base)
    scores = ranking.scores - small_part_penalty(problem, candidates)
    if not problem.config.load_check:
        return replace(ranking, scores=scores)
    loads = [candidate_load(problem, c) for c in candidates]
    held = np.array([holding(problem.config, load) for load in loads], bool)
    engagement = np.array([load.engagement for load in loads])
    first = held & chord_candidates(candidates) if problem.config.chords else None
    return replace(ranking, scores=scores + problem.config.engagement_weight * engagement, holds=held, first=first)


def chord_candidates(candidates: list[GraspCandidate]) -> np.ndarray:
    """Which candidates are chords at the pads' side edges (`antipodal.edge_pairs`)."""
    return np.array([c.edge_tan != 0.0 for c in candidates], bool)


def within_load(config: PlannerConfig, load_ratio: float, engagement: float) -> bool:
    """The load within what the pads resist (`max_load_ratio`), the object deep enough in them (`min_engagement`)."""
    return load_ratio <= config.max_load_ratio and engagement >= config.min_engagement


def holding(config: PlannerConfig, load: LoadCheck) -> bool:
    """Whether a grasp's pads hold the object (`within_load`)."""
    return within_load(config, load.utilisation, load.engagement)


def holds(config: PlannerConfig, grasp: Grasp) -> bool:
    """`holding` for a planned grasp (True when it was not load-checked)."""
    return grasp.load_ratio is None or grasp.engagement is None or within_load(config, grasp.load_ratio,
                                                                               grasp.engagement)


def arm_clear(config: PlannerConfig, grasp: Grasp) -> bool:
    """Whether a planned grasp's arm keeps `arm_clearance_m` off the scene's obstacle spheres (`arm_gap`; True
    when it was not checked)."""
    return grasp.arm_gap_m is None or grasp.arm_gap_m >= config.arm_clearance_m


def grasp_force(problem: _Problem, candidate: GraspCandidate) -> float | None:
    """Each pad's squeeze for the candidate (`grip_force`; None: the gripper's limit)."""
    known = problem.forces.get(id(candidate))
    if known is not None and known[0] is candidate:
        return known[1]
    force = grip_force(candidate.X_WG, candidate.width_m, problem.cloud.points, problem.table,
                       problem.config.max_pad_pressure_pa)
    problem.forces[id(candidate)] = (candidate, force)
    return force


def candidate_load(problem: _Problem, candidate: GraspCandidate, force_n: float | None = None) -> LoadCheck:
    """The load check (`grasp_quality.load_check`) of a candidate at its squeeze (`force_n`, default
    `grasp_force`'s)."""
    c = problem.config
    force = grasp_force(problem, candidate) if force_n is None else force_n
    known = problem.loads.get(id(candidate))
    if known is not None and known[0] is candidate and known[1] == force:
        return known[2]
    load = load_check(candidate.X_WG, candidate.width_m, problem.cloud.points, problem.table, problem.weight_n,
                      c.grip_force_limit_n if force is None else force, c.pad_friction,
                      lift_accel_m_s2=c.lift_accel_m_s2, edge_tan=candidate.edge_tan)
    problem.loads[id(candidate)] = (candidate, force, load)
    return load


def reachable(problem: _Problem, candidates: list[GraspCandidate], scores: np.ndarray, order: list[int],
              person_point: np.ndarray | None) -> tuple[list[Grasp], int]:
    """Stage 5: the best `runners_up + 1` feasible grasps in `order` (those whose open fingers clear the
    neighbours down to the grasp and whose pads close onto their contacts first, `closes_onto_contacts`, then
    those whose weight does not twist them out of the pads), and
    how many were blocked on the approach. Feasible: a straight approach on one IK branch, a hand-over pose
    on that branch (`presentable`), an opening of the fingers that clears the scene on the way down.
    With `load_check`, a grasp whose pads do not resist the load ranks after those that do (else one whose
    weight twists it out of the pads, `twist_ratio`)."""
    c, table = problem.config, problem.table
    feasible: list[tuple[bool, bool, Grasp]] = []
    blocked = 0
    for i in order[:c.max_ik_checks]:
        candidate = candidates[i]
        q = straight_approach(candidate.X_WG, c)
        if q is None:
            continue
        if c.presentable is not None and not c.presentable(candidate.X_WG, q, person_point):
            continue
        opening, clear_down = approach_opening(candidate, problem.scene_grid, problem.below_grid, table, c)
        if opening is None:
            blocked += 1
            continue
        # Among the feasible, a grasp the arm reaches with less joint travel from the observation pose ranks
        # higher (the paper weighs the approach; a far-flung arm configuration is where the motion gets
        # stuck): the best `runners_up + 1` of twice as many feasible grasps.
        travel = float(np.linalg.norm(q - c.q_reference))
        force = grasp_force(problem, candidate)
        twist = twist_ratio(candidate.X_WG, candidate.width_m, problem.cloud.points, table, problem.weight_n,
                            c.grip_force_limit_n if force is None else force, c.pad_friction)
        load = candidate_load(problem, candidate, force) if c.load_check else None
        slips = not holding(c, load) if load is not None else twist > c.max_twist_ratio
        closes = c.sweep_depth_m is None or closes_onto_contacts(candidate, opening, problem.own_grid,
                                                                   c.sweep_depth_m)
        chord_first = c.chords and candidate.edge_tan != 0.0 and not slips
        grasp = _to_grasp(candidate, scores[i] - c.travel_cost_per_rad * travel, q, force, opening, twist, load,
                          arm_gap(problem, candidate.X_WG, q))
        feasible.append((not (clear_down and closes and arm_clear(c, grasp)), slips, not chord_first, grasp))
        if len(feasible) >= 2 * (c.runners_up + 1):
            break
    ranked = sorted(feasible, key=lambda item: (item[0], item[1], item[2], -item[3].score))
    return [grasp for *_, grasp in ranked][:c.runners_up + 1], blocked


def arm_gap(problem: _Problem, X_WG: np.ndarray, q: np.ndarray) -> float | None:
    """The arm's own spheres' smallest gap to the scene's obstacle spheres at the grasp (`q`) and at its pre-grasp
    (solved nearest it); None with nothing to check. Below `arm_clearance_m` (`arm_clear`) the controller's
    avoidance holds the arm short of the grasp with nothing touched (e2e exploration 170916/1: four grasps of a
    large clamp "blocked" 0.8-2.2 cm short, the wrist's spheres 0-1 cm inside a tall neighbour's)."""
    c = problem.config
    if c.arm_gaps is None or not problem.obstacles:
        return None
    X_pre = X_WG.copy()
    X_pre[:3, 3] -= c.pregrasp_m * X_WG[:3, 2]
    q_pre = reach(X_pre, c, q)
    Q = np.array([q] if q_pre is None else [q, q_pre])
    centres = np.array([o.centre_W for o in problem.obstacles], float)
    radii = np.array([o.radius_m for o in problem.obstacles], float)
    return float(c.arm_gaps(Q, centres, radii).min())


def search(problem: _Problem, candidates: list[GraspCandidate], scores: np.ndarray, tiers, stage: int,
           person_point: np.ndarray | None, held: np.ndarray | None = None,
           first: np.ndarray | None = None) -> _Found:
    """The first of `tiers` of `stage` with a feasible grasp; the candidates `held` (whose pads resist their load)
    first (best score first within each)."""
    blocked, kept_any = 0, False
    by_score = np.argsort(-scores)
    if held is not None:
        by_score = by_score[np.argsort(~held[by_score], kind="stable")]
    if first is not None:
        by_score = by_score[np.argsort(~first[by_score], kind="stable")]
    for tier in tiers:
        if tier.stage != stage or not np.any(tier.keep):
            continue
        order = [i for i in by_score if tier.keep[i]]
        kept_any = True
        feasible, b = reachable(problem, candidates, scores, order, person_point)
        blocked += b
        if feasible:
            return _Found(feasible, len(order), tier.note, stage, blocked, True)
    return _Found([], blocked=blocked, kept_any=kept_any)


def _search_ranked(problem: _Problem, candidates: list[GraspCandidate], ranking: Ranking, stage: int) -> _Found:
    return search(problem, candidates, ranking.scores, ranking.tiers, stage, ranking.person_point, ranking.holds,
                  ranking.first)


def _with_more(problem: _Problem, candidates: list, seeds: np.ndarray | None) -> tuple[list, Ranking | None]:
    """Another sample from `seeds` added to `candidates` and the whole ranked again (None: it found none)."""
    more = sample(problem, seeds)
    if not more:
        return candidates, None
    candidates = candidates + more
    return candidates, rank(problem, candidates)


def _alternatives(problem: _Problem, found: _Found, person_point: np.ndarray | None) -> list[Grasp]:
    """One or two grasps leave nothing to try if the approach is blocked (a screwdriver beside a
    neighbour): more from another sample, of the same stage and no laxer tier. The plan's grasp stays
    first (ranking both samples together changed Table 6's grasps for the worse)."""
    allowed = allowed_region(problem)
    more = sample(problem, allowed if allowed is not None and allowed.any() else None)
    if not more:
        return []
    ranking = rank(problem, more)
    same = [t for t in ranking.tiers if t.stage == found.stage and t.note in (found.note, "")]
    return search(problem, more, ranking.scores, same, found.stage, person_point, ranking.holds,
                  ranking.first).feasible \
        if same else []


def tiered_search(problem: _Problem, candidates: list[GraspCandidate]) -> tuple[_Found, list[Grasp], Ranking, int]:
    """Stage 6: (what the winning tier found, the plan's grasps best first, the last ranking, how many
    candidates were ranked). Stage 0 on the first sample; when it finds no grasp, a second sample where
    the preference leaves the robot; then stage 1 (a part all round the object) with a third sample far
    from the part; then stage 2 (anything); a short list topped up from another sample."""
    c = problem.config
    ranking = rank(problem, candidates)
    found = _search_ranked(problem, candidates, ranking, 0)
    allowed = allowed_region(problem) if c.region_fallback and not found.feasible and not c.region_seeds else None
    if allowed is not None and allowed.any():
        # No grasp where the preference leaves the robot (a clamp's short jaws, a knife's blade): sample
        # again, every first contact there, and rank the two samples together. Only then: a plan that had
        # a grasp stays as it was (topping up short lists too changed Table 6's grasps for the worse).
        candidates, more = _with_more(problem, candidates, allowed)
        if more is not None:
            ranking = more
            found = _search_ranked(problem, candidates, ranking, 0)
    if not found.feasible and any(t.stage == 1 for t in ranking.tiers):
        # A part all round the object (a bowl's rim is the person's, or where people hold it): where the
        # pads hold it keeps off the part; then a third sample, every first contact far below it.
        tried = [_search_ranked(problem, candidates, ranking, 1)]
        far = far_from_part(problem) if c.region_fallback and not tried[0].feasible else None
        if far is not None and far.any():
            candidates, more = _with_more(problem, candidates, far)
            if more is not None:
                ranking = more
                for stage in (0, 1):                  # the new sample may keep the whole gripper off it, too
                    tried.append(_search_ranked(problem, candidates, ranking, stage))
                    if tried[-1].feasible:
                        break
        found = _combined(found, tried)
    if not found.feasible and any(t.stage == 2 for t in ranking.tiers):
        found = _combined(found, [_search_ranked(problem, candidates, ranking, 2)])
    feasible = found.feasible
    if feasible and c.region_fallback and (len(feasible) < c.min_alternatives or not holds(c, feasible[0])
                                           or not arm_clear(c, feasible[0])):
        # Few grasps, or none of them holds its load (the sample's only reachable ones turn out of the pads)
        # or keeps the arm clear of the scene: more from another sample; one of those that does goes first.
        extra = _alternatives(problem, found, ranking.person_point)
        first = []
        if not (holds(c, feasible[0]) and arm_clear(c, feasible[0])):
            first = [g for g in extra if holds(c, g) and arm_clear(c, g)][:1] or \
                ([g for g in extra if holds(c, g)][:1] if not holds(c, feasible[0]) else [])
        rest = [g for g in extra if not any(g is f for f in first)]
        room = c.runners_up + 1 - len(feasible) - len(first) if len(feasible) < c.min_alternatives else 0
        feasible = first + feasible + rest[:max(room, 0)]
    return found, feasible, ranking, len(candidates)


def no_candidate_reason(selection: Selection, cloud: ObjectCloud, table: TablePlane,
                        backend: str = "antipodal") -> str:
    """Why no antipodal grasp was found: the object wider than the stroke wherever two contacts face each
    other (`narrowest_antipodal_width`: a can 86 mm across; all but `NARROW_SHARE` of the sampled points, so
    that a few stray faces inside a scanned mesh do not hide a ball 10 cm across), or collisions."""
    width = narrowest_antipodal_width(cloud.points, cloud.normals, table.normal, quantile=NARROW_SHARE)
    if np.isfinite(width) and width + WIDTH_MARGIN_M > MAX_WIDTH_M:
        name = (selection.object_label or "object").replace("_", " ")
        return f"the {name} is {width * 100:.1f} cm across, the gripper opens {MAX_WIDTH_M * 100:.1f} cm"
    if backend == "contact_graspnet":
        return "Contact-GraspNet found no collision-free grasp on the object"
    return "no collision-free antipodal grasp on the object"


def plan_grasp(selection: Selection, segmentation: Segmentation, config: PlannerConfig,
               completion=None, standard_part_mask: np.ndarray | None = None,
               grasp_scorer=None, hand_predictor=None) -> GraspResult:
    """Algorithm 2 for one selection on the frame it was made in, stage by stage: `segmentation` gives
    that frame's points, its table plane and the camera's pose. `standard_part_mask`: where people
    usually hold this class. When no grasp keeps the fingers' outer margin against the scene
    (`finger_outside_margin_m`: an object tight between neighbours), planned again without it, said in
    the reason.

    Optional learned backends (`grasping/learned.py`): `completion(points, normals, camera)`,
    `grasp_scorer(candidates, points) -> scores`, `hand_predictor(points, normals, rng, count, region)`.
    """
    timing = {}
    start = time.perf_counter()
    points_W, table, X_WC = segmentation.points_W, segmentation.table, segmentation.X_WC
    if not selection.ok or selection.object_mask is None:
        return GraspResult(False, f"no object to grasp: {selection.reason}")
    if table is None:
        return GraspResult(False, "no table plane: cannot check the approach against the table")
    shaped = object_cloud(selection, points_W, X_WC[:3, 3], table, completion, config.catalog)
    if shaped is None:
        return GraspResult(False, "too few depth points on the object (depth holes?)")
    cloud, prior = shaped
    timing["cloud_s"] = time.perf_counter() - start
    preference = preference_region(selection, points_W, table, cloud, prior, config, standard_part_mask)
    scene, neighbours = scene_around(selection, points_W, table, cloud, prior)

    def planned(c: PlannerConfig, since: float) -> GraspResult:
        problem = _Problem(selection, c, points_W, table, cloud, prior, preference, scene, neighbours,
                           np.random.default_rng(c.seed), grasp_scorer)
        return _sampled_plan(problem, hand_predictor, dict(timing), start, since)

    result = planned(config, start + timing["cloud_s"])
    if result.ok or config.finger_outside_margin_m <= 0:
        return result
    relaxed = planned(replace(config, finger_outside_margin_m=0.0), time.perf_counter())
    if not relaxed.ok:
        return result
    margin_mm = config.finger_outside_margin_m * 1000
    return replace(relaxed, reason=f"{relaxed.reason}; the fingers' {margin_mm:g} mm outer margin relaxed "
                                   f"(with it: {result.reason})")


def _sampled_plan(problem: _Problem, hand_predictor, timing: dict, start: float, since: float) -> GraspResult:
    """Stages 3-5 on one problem: sampling, the person's hands, the tiered search; stage times from `since`,
    the total from `start`."""
    from scipy.spatial import cKDTree
    selection, config, cloud, table = problem.selection, problem.config, problem.cloud, problem.table
    setting = problem.preference.setting
    preference, points_W = problem.preference, problem.points_W
    candidates = first_sample(problem)
    timing["candidates_s"] = time.perf_counter() - since
    if not candidates:
        return GraspResult(False, no_candidate_reason(selection, cloud, table, config.backend),
                           setting=setting, timing_s=timing)
    if setting == "none":
        predicted = (hand_predictor or predict_hands)(cloud.points, cloud.normals, problem.rng, config.hands,
                                                      preference.region)
        problem.hands = tuple(h.X_WH for h in predicted)
        if preference.enforced:
            problem.standard_tree = cKDTree(cloud.points[preference.region])
    problem.scene_grid = PointGrid(problem.scene)
    problem.below_grid = PointGrid(down_cloud(problem.neighbours, cloud))
    problem.own_grid = PointGrid(cloud.points) if config.sweep_depth_m is not None else None
    problem.weight_n = hull_weight_n(cloud.points, config.density_kg_m3)
    timing["preferences_s"] = time.perf_counter() - since - timing["candidates_s"]
    problem.obstacles = obstacles = scene_obstacles(selection, points_W, table)
    found, feasible, ranking, ranked = tiered_search(problem, candidates)
    timing["reachability_s"] = time.perf_counter() - since - timing["candidates_s"] - timing["preferences_s"]
    timing["total_s"] = time.perf_counter() - start
    hands = problem.hands
    if not found.kept_any:
        return GraspResult(False, ranking.reason_none, hands=hands, setting=setting, candidates=ranked,
                           timing_s=timing, obstacles=obstacles)
    if not feasible:
        why = "reachable by the arm" if not found.blocked else \
            f"reachable with a clear approach ({found.blocked} blocked)"
        return GraspResult(False, f"no preferred grasp is {why}", hands=hands, setting=setting,
                           candidates=ranked, timing_s=timing, obstacles=obstacles)
    reason = f"best of {found.kept} preferred grasps ({setting}); reachable{found.note}"
    return GraspResult(True, reason, feasible[0], tuple(feasible[1:]), hands, setting, ranked, found.kept, timing,
                       ranking.person_point, obstacles)
