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
   the arm itself; the fingers opened as wide as the neighbours allow on the way down,
   the table cleared. The best feasible grasp wins.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from handover_drake.grasping.antipodal import MAX_WIDTH_M, GraspCandidate, collides_many, sample_grasps
from handover_drake.grasping.cloud import clean_cloud, complete_by_extrusion, masked_points
from handover_drake.grasping.cograsp import cograsp_scores, gripper_points, hand_points, pad_points
from handover_drake.grasping.grip_force import MAX_PAD_PRESSURE_PA, grip_force, hull_weight_n, twist_ratio
from handover_drake.grasping.hands import predict_hands
from handover_drake.grasping.shape_prior import fit_shape_prior, instance_from_mask
from handover_drake.grasping.ur5e_ik import PLANNING_LIMITS, closest_solution, inverse, within_limits
from handover_drake.messages import Grasp, GraspResult, Obstacle, Selection
from handover_drake.models.catalog import load_catalog
from handover_drake.perception.segmentation import CameraIntrinsics, TablePlane

GRASP_FRAME_IN_TOOL0_M = 0.135      # grasp_frame of the gripper model, along tool0's z
FLAT_M = 0.03                       # objects lower than this are completed by extrusion


@dataclass
class PlannerConfig:
    """How the planner searches; the robot's base and reference pose for reachability."""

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
    pregrasp_m: float = 0.10
    max_ik_checks: int = 80
    runners_up: int = 9                   # alternatives the supervisor tries when an approach is blocked
    min_alternatives: int = 3             # fewer feasible grasps than this: more from another sample
    travel_cost_per_rad: float = 0.25     # score lost per radian of joint travel from q_reference to the grasp
    region_seeds: bool = False            # first contacts sampled where the preference leaves the robot
                                          # (Algorithm 2's region): Table 5 +2 points, Table 6 -15 (measured)
    region_fallback: bool = True          # ... only when the plain sample leaves no feasible grasp
    max_pad_pressure_pa: float = MAX_PAD_PRESSURE_PA  # the grip force on a thin plate: this over the patch
    seed: int = 0
    accept_q: object = None               # q -> bool, e.g. the arm model's self-collision check
    presentable: object = None            # (X_WG, q, p_W_person_part) -> bool: the hand-over pose is reached
                                          # from the grasp without the arm turning over (supervision)
    approach_margin_m: float = 0.0        # the gripper's boxes may grow by this along the approach
    opening_margins_m: tuple[float, ...] = (0.03, 0.02)  # the fingers approach fully open or, where that
                                          # meets a neighbour, opened to the grasp's width plus one of these
    open_fingers_at_grasp: bool = True    # the open fingers must clear the scene down to the grasp, too
                                          # (with only the full stroke: e2e 40 -> 37 of the first 52)
    grip_force_limit_n: float = 60.0      # each pad's squeeze at most (the scenario's gripper)
    density_kg_m3: float = 1000.0         # the object's weight guessed from its cloud's hull: the catalog's
                                          # classes weigh 250-3500 kg/m3 of their meshes (median 800)
    pad_friction: float = 0.8             # the friction the pads are counted on (the antipodal cone's)
    max_twist_ratio: float = 1.0          # a grasp whose weight twists it harder than the pads resist
                                          # (`grip_force.twist_ratio`) ranks after those that hold
    small_part_fraction: float = 0.01     # parts whose box is under this of the object's: a stem, a trigger
                                          # (the catalog's next smallest are 1.7%: a lemon's tip, a cap)
    small_part_penalty: float = 10.0      # score lost by a grasp with a contact on one (0: none lost)
    timing: dict = field(default_factory=dict)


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


def X_tool0_G() -> np.ndarray:
    X = np.eye(4)
    X[2, 3] = GRASP_FRAME_IN_TOOL0_M
    return X


def reach(X_WG: np.ndarray, config: PlannerConfig, q_near: np.ndarray | None = None) -> np.ndarray | None:
    """Joint angles putting the grasp frame at X_WG nearest `q_near` (default the reference), or None
    (out of reach or limits)."""
    X_base_tool0 = np.linalg.inv(config.X_W_base) @ X_WG @ np.linalg.inv(X_tool0_G())
    reference = config.q_reference if q_near is None else q_near
    return closest_solution(X_base_tool0, reference, PLANNING_LIMITS, config.accept_q)


def straight_approach(X_WG: np.ndarray, config: PlannerConfig, steps: int = 2,
                      max_step_rad: float = 0.6) -> np.ndarray | None:
    """The grasp's joint angles at the end of a straight approach from the pre-grasp on one IK branch:
    each point of the line solved nearest the last one, no joint jumping more than `max_step_rad`
    between points (a jump is a change of branch the arm cannot make on the line); None if not.

    The line starts from the pre-grasp's solution nearest the reference pose; when that branch leaves
    the limits on the way down (an object by the robot's base folds the elbow past its limit), from the
    next nearest, and so on: the wrist turned over may reach it all the way.
    """
    lines = []
    for back in np.linspace(config.pregrasp_m, 0.0, steps + 1):
        X = X_WG.copy()
        X[:3, 3] -= back * X_WG[:3, 2]
        lines.append(inverse(np.linalg.inv(config.X_W_base) @ X @ np.linalg.inv(X_tool0_G())))
    accept = config.accept_q

    def follow(q_start: np.ndarray) -> np.ndarray | None:
        q_last = q_start
        for solutions in lines[1:]:
            q = next((q for q in within_limits(solutions, q_last, PLANNING_LIMITS) if accept is None or accept(q)),
                     None)
            if q is None or np.max(np.abs(q - q_last)) > max_step_rad:
                return None
            q_last = q
        return q_last

    for q_start in within_limits(lines[0], config.q_reference, PLANNING_LIMITS):
        if accept is not None and not accept(q_start):
            continue
        if follow(q_start) is None:          # the line first (cheap); the route only for a branch that reaches
            continue
        if accept is not None:
            q_start = free_route_turn(config.q_reference, q_start, accept)
            if q_start is None:
                continue
        q_end = follow(q_start)
        if q_end is not None:
            return q_end
    return None


def free_route_turn(q_from: np.ndarray, q_to: np.ndarray, accept, checks: int = 20,
                    tries: int = 8) -> np.ndarray | None:
    """`q_to` with each joint turned by 0 or 2 pi (within the planning limits) so that the straight
    joint-space route from `q_from` passes `accept` at `checks` points along it: of the `tries` nearest
    turns, the nearest that does; None if none does (or `q_to` itself fails).

    The RMP controller's configuration attractor leads the arm about that route: turning the wrist the
    short way round may fold the gripper into the forearm when the other way is clear (measured: a
    knife by the base, the wrist stuck against the arm for 10 s).
    """
    q_from, q_to = np.asarray(q_from, float), np.asarray(q_to, float)
    if not accept(q_to):
        return None
    other = q_to - np.sign(q_to) * 2 * np.pi
    free = np.abs(other) <= PLANNING_LIMITS + 1e-9
    joints = np.flatnonzero(free)
    options = []
    for bits in range(2 ** len(joints)):
        q = q_to.copy()
        for k, j in enumerate(joints):
            if bits >> k & 1:
                q[j] = other[j]
        options.append((float(np.sum((q - q_from) ** 2)), bits, q))
    for _, _, q in sorted(options, key=lambda item: item[:2])[:tries]:
        if all(accept(q_from + s * (q - q_from)) for s in np.linspace(0.0, 1.0, checks)[1:-1]):
            return q
    return None


def voxel_points(points: np.ndarray, cell_m: float) -> np.ndarray:
    """One point per occupied voxel (the first): a cheap, deterministic downsampling."""
    _, first = np.unique(np.floor(points / cell_m).astype(np.int64), axis=0, return_index=True)
    return points[np.sort(first)]


def standard_area(selection: Selection, points_W: np.ndarray, table: TablePlane) -> np.ndarray | None:
    """The image mask of where people usually hold the selected class (its standard part), if found."""
    from handover_drake.perception.parts import locate_part

    cls = load_catalog().classes.get(selection.object_label or "")
    if cls is None:
        return None
    region = locate_part(instance_from_mask(points_W, selection.object_mask, table), table, cls.name,
                         cls.standard_part)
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
    _, cell_of, counts = np.unique(np.floor(points / cell_m).astype(np.int64), axis=0, return_inverse=True,
                                   return_counts=True)
    cell_of = cell_of.ravel()
    spheres = []
    for k in np.flatnonzero(counts >= min_points):
        members = points[cell_of == k]
        centre = members.mean(axis=0)
        radius = float(np.linalg.norm(members - centre, axis=1).max())
        spheres.append(Obstacle(centre, radius, "object", f"scene cell {k}"))
    return tuple(spheres)


def approach_openings(candidate: GraspCandidate, config: PlannerConfig) -> list[float]:
    """The openings the fingers may approach with, widest first: the full stroke, then the grasp's width
    plus each of `opening_margins_m` (narrower than the stroke only)."""
    narrower = [candidate.width_m + margin for margin in config.opening_margins_m
                if candidate.width_m + margin < MAX_WIDTH_M]
    return [MAX_WIDTH_M, *sorted(narrower, reverse=True)]


def approach_opening(candidate: GraspCandidate, scene_tree: cKDTree, neighbour_tree: cKDTree | None,
                     table: TablePlane, config: PlannerConfig) -> tuple[float | None, bool]:
    """(opening, clear down to the grasp): the widest opening (`approach_openings`) with which the
    gripper, grown by `approach_margin_m` (the arm follows the line only so closely), clears the scene
    along the approach from the pre-grasp in and, when `open_fingers_at_grasp`, the neighbours
    (`neighbour_tree`) still open down to the grasp (the fingers close only there; on the object itself
    a finger stopped short still closes). When no opening clears the neighbours down to the grasp, the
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
        if np.any(collides_many(line, opening, scene_tree, None, 0.0, inflate_m=config.approach_margin_m)):
            continue
        passed = float(opening)
        if (not config.open_fingers_at_grasp or neighbour_tree is None
                or not np.any(collides_many(down, opening, neighbour_tree, None, 0.0))):
            return passed, True
    return passed, False


def _to_grasp(candidate: GraspCandidate, score: float, q: np.ndarray | None, force_n: float | None,
              opening_m: float | None, twist: float | None = None) -> Grasp:
    return Grasp(candidate.X_WG, candidate.width_m, candidate.contact_W, candidate.approach_W, candidate.baseline_W,
                 float(score), q, force_n, opening_m, twist)


def plan_grasp(selection: Selection, points_W: np.ndarray, depth_m: np.ndarray, K: CameraIntrinsics,
               X_WC: np.ndarray, table: TablePlane | None, config: PlannerConfig,
               completion=None, standard_part_mask: np.ndarray | None = None,
               grasp_scorer=None, hand_predictor=None) -> GraspResult:
    """Algorithm 2 for one selection. `standard_part_mask`: where people usually hold this class.

    Optional learned backends (`grasping/learned.py`): `completion(points, normals, camera)`,
    `grasp_scorer(candidates, points) -> scores`, `hand_predictor(points, normals, rng, count, region)`.
    """
    timing = {}
    start = time.perf_counter()
    if not selection.ok or selection.object_mask is None:
        return GraspResult(False, f"no object to grasp: {selection.reason}")
    if table is None:
        return GraspResult(False, "no table plane: cannot check the approach against the table")
    camera = X_WC[:3, 3]
    visible = masked_points(points_W, selection.object_mask)
    if len(visible) < 30:
        return GraspResult(False, "too few depth points on the object (depth holes?)")
    points, normals = clean_cloud(visible, camera)
    prior = None
    if completion is not None:
        cloud = completion(points, normals, camera)
    else:
        prior = fit_shape_prior(selection.object_label, points_W, selection.object_mask, table,
                                selection.object_fit)
        # Flat objects are prisms seen from above: extrusion is exact for them. Taller ones overhang
        # (a drill's barrel, a bowl's wall) and take the template's hidden surfaces.
        cloud = prior.complete(points, normals, table) if prior is not None and prior.height_m > FLAT_M else \
            complete_by_extrusion(points, normals, table)
    timing["cloud_s"] = time.perf_counter() - start

    # Which object points belong to the part (labelled from the nearest observed pixel's mask).
    setting = "none"
    part_points = None
    if selection.part_mask is not None and selection.part_mask.any() and selection.holder is not None:
        setting = "robot part" if selection.holder == "robot" else "human part"
        part_points = masked_points(points_W, selection.part_mask & selection.object_mask)
    by_prior = prior is not None and selection.part in prior.parts
    if by_prior:
        part_points = prior.part_points(selection.part)         # seen or not: the template knows where it is
    step = (slice(None, None, 2), slice(None, None, 2))
    valid = np.all(np.isfinite(points_W[step]), axis=-1)
    if prior is not None:
        valid &= ~selection.object_mask[step]                 # the object itself: its completed cloud below
    frame_points = points_W[step][valid]
    near = frame_points[(np.linalg.norm(frame_points - cloud.points.mean(axis=0), axis=1) < 0.2)
                        & (table.height(frame_points) > 0.003)]          # the table itself is checked as a plane
    # The camera looks down: what it sees of the neighbours is their tops. Everything under a seen
    # point, down to the table, is taken as solid (2.5D), so the gripper's housing cannot sweep
    # through a neighbour's unseen side.
    own = cloud.points if prior is not None else cloud.points[~cloud.observed]
    neighbours = extrude_to_table(voxel_points(near, 0.005), table)
    scene = voxel_points(np.vstack([neighbours, own]), 0.005)
    # With no preference: where people usually hold this class (kept free when some grasp can).
    region = None
    cls = load_catalog().classes.get(selection.object_label or "")
    if setting == "none":
        if standard_part_mask is None and prior is not None and cls is not None:
            region = prior.on_part(cloud.points, cls.standard_part)
        else:
            if standard_part_mask is None:
                standard_part_mask = standard_area(selection, points_W, table)
            if standard_part_mask is not None and standard_part_mask.any():
                standard = masked_points(points_W, standard_part_mask & selection.object_mask)
                if len(standard):
                    region = cKDTree(standard).query(cloud.points)[0] <= config.contact_tolerance_m
    enforced = region is not None and region.any() and (cls is None or cls.standard_part != "body")

    def allowed_region() -> np.ndarray | None:
        """The cloud points the preference leaves to the robot (Algorithm 2 feeds them to the grasp
        network); None: no preference. Computed only when sampling needs it."""
        if setting == "robot part" and len(part_points):
            return prior.on_part(cloud.points, selection.part) if by_prior else \
                cKDTree(table.flatten(part_points)).query(table.flatten(cloud.points))[0] <= config.contact_tolerance_m
        if setting == "human part" and len(part_points):
            return cKDTree(part_points).query(cloud.points)[0] >= config.human_min_clearance_m
        return ~region if enforced else None

    def far_from_part() -> np.ndarray | None:
        """The cloud points at least `human_clearance_m` from the person's part (or the standard area)."""
        part = part_points if setting == "human part" else cloud.points[region] if enforced else None
        if part is None or not len(part):
            return None
        return cKDTree(part).query(cloud.points)[0] >= config.human_clearance_m

    rng = np.random.default_rng(config.seed)

    def sample(seeds: np.ndarray | None) -> list[GraspCandidate]:
        """Antipodal candidates on the cloud, first contacts from `seeds` (None: anywhere)."""
        return sample_grasps(cloud.points, cloud.normals, scene, table.normal, table.offset, rng,
                             samples=config.samples, approaches=config.approaches, seeds=seeds)

    candidates = sample(allowed_region() if config.region_seeds else None)
    if not candidates and config.region_fallback and not config.region_seeds:
        # Every pair of the plain sample collides (a small clamp lying against a mug, its own other arm
        # under a finger): a second sample, every first contact where the preference leaves the robot.
        allowed = allowed_region()
        if allowed is not None and allowed.any():
            candidates = sample(allowed)
    timing["candidates_s"] = time.perf_counter() - start - timing["cloud_s"]
    if not candidates:
        return GraspResult(False, "no collision-free antipodal grasp on the object", setting=setting, timing_s=timing)

    hands: list[np.ndarray] = []
    if setting == "none":
        predicted = (hand_predictor or predict_hands)(cloud.points, cloud.normals, rng, config.hands, region)
        hands = [h.X_WH for h in predicted]
    standard_tree = cKDTree(cloud.points[region]) if setting == "none" and enforced else None

    def rank(candidates: list[GraspCandidate]):
        """(scores, tiers, reason when no tier keeps one, the person's point). Tiers (keep, a note on
        relaxed margins, stage) are tried in order for a feasible grasp, stage by stage: 0 on the first
        sample and with the second; 1 (where the pads hold it, for a part all round the object) then,
        and with a third sample far from the part; 2 (anything) last."""
        tiers = []
        scores = np.array([c.quality for c in candidates]) if grasp_scorer is None \
            else np.asarray(grasp_scorer(candidates, cloud.points), float)
        centres = np.array([c.X_WG[:3, 3] for c in candidates])
        if setting == "robot part":
            held = hold_points(candidates)
            near_side, far_side = held[:, 0], held[:, 1]
            if by_prior:
                keep = prior.on_part(near_side, selection.part) & prior.on_part(far_side, selection.part)
                others = prior.points_W[prior.part_index != prior.parts.index(selection.part)]
                depth_in_part = cKDTree(others).query(centres)[0] if len(others) else np.full(len(centres), 0.02)
            else:
                # Part membership seen from above (completed walls lie under the part's outline).
                flat = table.flatten
                tree = cKDTree(flat(part_points))
                keep = ((tree.query(flat(near_side))[0] <= config.contact_tolerance_m)
                        & (tree.query(flat(far_side))[0] <= config.contact_tolerance_m))
                others = masked_points(points_W, selection.object_mask & ~selection.part_mask)
                depth_in_part = cKDTree(flat(others)).query(flat(centres))[0] if len(others) \
                    else np.full(len(centres), 0.02)
            # Deep inside the part beats its edge (the part's outline is an estimate).
            scores = scores + np.minimum(depth_in_part / 0.02, 1.0)
            tiers.append((keep, "", 0))
            reason_none = "no grasp with both fingers on the robot's part"
            person_point = others.mean(axis=0) if len(others) else None
        elif setting == "human part":
            tree = cKDTree(part_points)
            clearance = _clearances(tree, candidates, pads_only=True)
            body = _clearances(tree, candidates)
            keep = (clearance >= config.human_clearance_m) & (body >= config.human_body_clearance_m)
            if keep.any():
                tiers.append((keep, "", 0))
            else:
                # A small object (a clamp's short jaws) leaves no room for the full margin: the smaller
                # one, said in the result, rather than no handover.
                keep = (clearance >= config.human_min_clearance_m) & (body >= config.human_min_body_clearance_m)
                note = (f"; margin relaxed: the pads keep {config.human_min_clearance_m * 100:.1f} cm "
                        f"off the person's part (no grasp keeps {config.human_clearance_m * 100:.0f} cm)")
                tiers.append((keep, note, 0))
            # A part all round the object (a bowl's rim): the fingers cannot reach the rest without passing
            # it. Last: where the pads hold it keeps off the part; the fingers may pass it, not touch it.
            hold = (_hold_clearances(tree, candidates) >= config.human_hold_clearance_m) \
                & (body >= config.human_hold_body_clearance_m)
            note = (f"; margin relaxed: the pads hold it {config.human_hold_clearance_m * 100:.1f} cm off the "
                    f"person's part, the fingers pass it {config.human_hold_body_clearance_m * 100:.1f} cm away")
            tiers.append((hold, note, 1))
            scores = scores + np.minimum(clearance / 0.05, 1.0)          # farther from the person's part is better
            reason_none = (f"no grasp keeps its pads {config.human_min_clearance_m * 100:.1f} cm and the gripper "
                           f"{config.human_min_body_clearance_m * 100:.1f} cm off the person's part")
            person_point = part_points.mean(axis=0)
        else:
            c = cograsp_scores([gripper_points(g.X_WG, g.width_m) for g in candidates],
                               np.array([g.approach_W for g in candidates]),
                               [hand_points(X) for X in hands], np.array([X[:3, 2] for X in hands]))
            scores = c["C"] + 0.5 * scores          # quality breaks near ties
            everything = np.ones(len(candidates), bool)
            if standard_tree is not None:
                # Where people usually hold it stays free when some grasp can leave it free (unless that
                # is the object's body, an apple's: the robot would hold it by its stem).
                standard = _clearances(standard_tree, candidates)
                clear = standard >= config.standard_clearance_m
                if clear.any():
                    tiers.append((clear, "", 0))
                else:
                    # All round the object (a bowl's rim): where the pads hold it, at least; anything last.
                    hold = (_hold_clearances(standard_tree, candidates) >= config.human_hold_clearance_m) \
                        & (standard >= config.human_hold_body_clearance_m)
                    note = (f"; where people hold it is kept {config.human_hold_clearance_m * 100:.1f} cm from where "
                            f"the pads hold it, the fingers pass it")
                    tiers.append((hold, note, 1))
                    tiers.append((everything, "", 2))
            else:
                tiers.append((everything, "", 0))
            reason_none = "no grasp"
            person_point = cloud.points[region].mean(axis=0) if region is not None and region.any() else \
                (hands[0][:3, 3] if hands else None)
        if prior is not None and config.small_part_penalty:
            # A stem or a trigger is no place to hold an object by (the pads squeeze a 5 mm apple stem out,
            # and the apple with it): grasps on such a part are tried after every other.
            exempt = selection.part if setting == "robot part" else None
            small = small_parts(cls, config.small_part_fraction, exempt)
            if small:
                held = hold_points(candidates)[:, :2].reshape(-1, 3)
                on_small = np.zeros(len(held), bool)
                for part in small:
                    if part in prior.parts:
                        on_small |= prior.on_part(held, part)
                scores = scores - config.small_part_penalty * on_small.reshape(-1, 2).any(axis=1)
        return scores, tiers, reason_none, person_point

    scene_tree = cKDTree(scene)
    neighbour_tree = cKDTree(neighbours.reshape(-1, 3))
    weight_n = hull_weight_n(cloud.points, config.density_kg_m3)

    def reachable(candidates: list[GraspCandidate], scores: np.ndarray, order: list[int], person_point):
        """The best `runners_up + 1` feasible grasps in `order` (those whose open fingers clear the
        neighbours down to the grasp first), and how many were blocked on the approach."""
        feasible: list[tuple[bool, bool, Grasp]] = []
        blocked = 0
        for i in order[:config.max_ik_checks]:
            candidate = candidates[i]
            q = straight_approach(candidate.X_WG, config)
            if q is None:
                continue
            if config.presentable is not None and not config.presentable(candidate.X_WG, q, person_point):
                continue
            opening, clear_down = approach_opening(candidate, scene_tree, neighbour_tree, table, config)
            if opening is None:
                blocked += 1
                continue
            # Among the feasible, a grasp the arm reaches with less joint travel from the observation pose
            # ranks higher (the paper weighs the approach; a far-flung arm configuration is where the motion
            # gets stuck): the best `runners_up + 1` of twice as many feasible grasps.
            travel = float(np.linalg.norm(q - config.q_reference))
            force = grip_force(candidate.X_WG, candidate.width_m, cloud.points, table, config.max_pad_pressure_pa)
            twist = twist_ratio(candidate.X_WG, candidate.width_m, cloud.points, table, weight_n,
                                config.grip_force_limit_n if force is None else force, config.pad_friction)
            feasible.append((not clear_down, twist > config.max_twist_ratio, _to_grasp(
                candidate, scores[i] - config.travel_cost_per_rad * travel, q, force, opening, twist)))
            if len(feasible) >= 2 * (config.runners_up + 1):
                break
        ranked = sorted(feasible, key=lambda item: (item[0], item[1], -item[2].score))
        return [grasp for *_, grasp in ranked][:config.runners_up + 1], blocked

    def search(candidates: list[GraspCandidate], scores: np.ndarray, tiers, stage: int, person_point) -> _Found:
        """The first tier of `stage` with a feasible grasp."""
        blocked, kept_any = 0, False
        for keep, note, tier_stage in tiers:
            if tier_stage != stage or not np.any(keep):
                continue
            order = [i for i in np.argsort(-scores) if keep[i]]
            kept_any = True
            feasible, b = reachable(candidates, scores, order, person_point)
            blocked += b
            if feasible:
                return _Found(feasible, len(order), note, stage, blocked, True)
        return _Found([], blocked=blocked, kept_any=kept_any)

    scores, tiers, reason_none, person_point = rank(candidates)
    timing["preferences_s"] = time.perf_counter() - start - timing["cloud_s"] - timing["candidates_s"]
    obstacles = scene_obstacles(selection, points_W, table)
    found = search(candidates, scores, tiers, 0, person_point)
    allowed = allowed_region() if config.region_fallback and not found.feasible and not config.region_seeds else None
    if allowed is not None and allowed.any():
        # No grasp where the preference leaves the robot (a clamp's short jaws, a knife's blade): sample
        # again, every first contact there, and rank the two samples together. Only then: a plan that
        # had a grasp stays as it was (topping up short lists too changed Table 6's grasps for the worse).
        more = sample(allowed)
        if more:
            candidates = candidates + more
            scores, tiers, reason_none, person_point = rank(candidates)
            found = search(candidates, scores, tiers, 0, person_point)
    if not found.feasible and any(t[2] == 1 for t in tiers):
        # A part all round the object (a bowl's rim is the person's, or where people hold it): where the
        # pads hold it keeps off the part; then a third sample, every first contact far below it.
        tried = [search(candidates, scores, tiers, 1, person_point)]
        far = far_from_part() if config.region_fallback and not tried[0].feasible else None
        more = sample(far) if far is not None and far.any() else []
        if more:
            candidates = candidates + more
            scores, tiers, reason_none, person_point = rank(candidates)
            for stage in (0, 1):                  # the new sample may keep the whole gripper off it, too
                tried.append(search(candidates, scores, tiers, stage, person_point))
                if tried[-1].feasible:
                    break
        found = _combined(found, tried)
    if not found.feasible and any(t[2] == 2 for t in tiers):
        found = _combined(found, [search(candidates, scores, tiers, 2, person_point)])
    feasible = found.feasible
    if feasible and len(feasible) < config.min_alternatives and config.region_fallback:
        # One or two grasps and nothing to try if the approach is blocked (a screwdriver beside a
        # neighbour): more alternatives from another sample, of the same stage. The plan's grasp stays
        # first (ranking both samples together changed Table 6's grasps for the worse).
        allowed = allowed_region()
        more = sample(allowed if allowed is not None and allowed.any() else None)
        if more:
            more_scores, more_tiers, _, _ = rank(more)
            same = [t for t in more_tiers if t[2] == found.stage and t[1] in (found.note, "")]  # as strict, or more
            if same:
                extra = search(more, more_scores, same, found.stage, person_point).feasible
                feasible = feasible + extra[:config.runners_up + 1 - len(feasible)]
    timing["reachability_s"] = time.perf_counter() - start - sum(timing.values())
    timing["total_s"] = time.perf_counter() - start
    if not found.kept_any:
        return GraspResult(False, reason_none, hands=tuple(hands), setting=setting, candidates=len(candidates),
                           timing_s=timing, obstacles=obstacles)
    if not feasible:
        why = "reachable by the arm" if not found.blocked else \
            f"reachable with a clear approach ({found.blocked} blocked)"
        return GraspResult(False, f"no preferred grasp is {why}", hands=tuple(hands), setting=setting,
                           candidates=len(candidates), timing_s=timing, obstacles=obstacles)
    reason = f"best of {found.kept} preferred grasps ({setting}); reachable{found.note}"
    return GraspResult(True, reason, feasible[0],
                       tuple(feasible[1:]), tuple(hands), setting, len(candidates), found.kept, timing,
                       person_point, obstacles)
