"""The controllers' view of the arm: kinematics and inverse dynamics from a MultibodyPlant.

`ArmModel` wraps the control plant (`station.make_arm_control_plant`: the UR5e with the
gripper as one payload) and evaluates, for a state (q, v), everything the RMP policy
needs as plain arrays (`rmp.policy.ArmSnapshot`): the grasp frame's pose, spatial
velocity, Jacobian and bias acceleration (Jdot v), and the same for the collision
spheres on the links. Jacobians and Jdot v come from the plant, not finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces

from handover_drake.grasping.ur5e_ik import _dh_one, forward, frames_many, points_many
from handover_drake.gripper import (
    CAMERA_BOX,
    FINGER_BACK_M,
    FINGER_HALF_WIDTH_M,
    FINGER_THICKNESS_M,
    PAD_FIELD_PAST_TIP_M,
    PAD_HALF_DEPTH_M,
    PALM_BOX,
    STROKE_M,
)
from handover_drake.rmp.policy import ArmSnapshot, ControlPoints
from handover_drake.scenario import Scenario


@dataclass(frozen=True)
class SphereOnLink:
    """A collision sphere on a robot link: frame name, centre in that frame, radius."""

    frame: str
    p_F: tuple[float, float, float]
    radius_m: float
    gripper: bool = False        # on the gripper (its place at the goal is known from the grasp frame)
    finger: bool = False         # on a finger: it moves across with the opening (at x = opening / 2 + 1.25 cm)



# Spheres covering the UR5e's capsules and the gripper housing (ur5e.urdf, parallel_gripper.sdf).
CONTROL_SPHERES = (
    SphereOnLink("upper_arm_link", (-0.03, 0.0, 0.138), 0.06),
    SphereOnLink("upper_arm_link", (-0.21, 0.0, 0.138), 0.06),
    SphereOnLink("upper_arm_link", (-0.39, 0.0, 0.138), 0.06),
    SphereOnLink("forearm_link", (-0.06, 0.0, 0.007), 0.05),
    SphereOnLink("forearm_link", (-0.20, 0.0, 0.007), 0.05),
    SphereOnLink("forearm_link", (-0.34, 0.0, 0.007), 0.05),
    SphereOnLink("wrist_1_link", (0.0, -0.05, 0.0), 0.045),
    SphereOnLink("wrist_2_link", (0.0, 0.045, 0.0), 0.045),
    SphereOnLink("wrist_3_link", (0.0, 0.0, -0.025), 0.04),
    SphereOnLink("grasp_frame", (0.035, 0.0, -0.075), 0.04, gripper=True),     # housing, both halves
    SphereOnLink("grasp_frame", (-0.035, 0.0, -0.075), 0.04, gripper=True),
    SphereOnLink("grasp_frame", (0.0, 0.045, -0.105), 0.03, gripper=True),     # the wrist camera
    SphereOnLink("grasp_frame", (0.055, 0.0, -0.02), 0.02, gripper=True, finger=True),   # the fingers (open)
    SphereOnLink("grasp_frame", (-0.055, 0.0, -0.02), 0.02, gripper=True, finger=True),
    SphereOnLink("grasp_frame", (0.0, 0.0, 0.0), 0.0, gripper=True),           # between the pads (the object)
)


@dataclass(frozen=True)
class LinkCapsule:
    """A link's collision capsule: frame name, the ends of its axis in that frame, radius."""

    frame: str
    a_F: tuple[float, float, float]
    b_F: tuple[float, float, float]
    radius_m: float


@dataclass(frozen=True)
class GripperBox:
    """A box of the gripper's collision geometry in the grasp frame: centre, half extents along G's axes."""

    name: str
    centre_G: tuple[float, float, float]
    half_m: tuple[float, float, float]

    @classmethod
    def of(cls, name: str, bounds) -> GripperBox:
        """From (x, y, z) (low, high) bounds in the grasp frame (`gripper.PALM_BOX`'s form)."""
        return cls(name, tuple((lo + hi) / 2 for lo, hi in bounds), tuple((hi - lo) / 2 for lo, hi in bounds))


# The self-collision check's geometry, where the gripper meets the arm: the collision capsules of the
# upper arm and the forearm as ur5e.urdf has them, and the gripper's boxes as parallel_gripper.sdf has
# them (its grasp frame sits 0.135 m up gripper_base). The control spheres leave the forearm's wrist end
# (x -0.39 to -0.44) and gaps between their centres uncovered, and a box's corners stick 2 cm out of them:
# measured, a drill's route from the observation pose ran the housing 10 mm into the forearm with every
# sphere 1.5 cm apart, and the arm stopped against itself (Table 6, seed 160).
LINK_CAPSULES = (
    LinkCapsule("upper_arm_link", (0.0, 0.0, 0.138), (-0.425, 0.0, 0.138), 0.056),
    LinkCapsule("forearm_link", (0.0, 0.0, 0.007), (-0.3922, 0.0, 0.007), 0.045),
)
_FINGERS_OPEN_X_M = STROKE_M / 2 + FINGER_THICKNESS_M
GRIPPER_BOXES = (
    GripperBox.of("housing", PALM_BOX),
    GripperBox.of("camera_mount", CAMERA_BOX),
    # Both fingers and their pads at any opening, out to the fully open fingers' outer faces; the pads'
    # collision boxes reach past their tips.
    GripperBox.of("fingers", ((-_FINGERS_OPEN_X_M, _FINGERS_OPEN_X_M), (-FINGER_HALF_WIDTH_M, FINGER_HALF_WIDTH_M),
                              (-FINGER_BACK_M, PAD_HALF_DEPTH_M + PAD_FIELD_PAST_TIP_M))),
)


class ArmModel:
    """Kinematics, Jacobians and inverse dynamics of the control plant, as numpy arrays."""

    def __init__(self, plant: MultibodyPlant, spheres: tuple[SphereOnLink, ...] = CONTROL_SPHERES):
        self.plant = plant
        self.context = plant.CreateDefaultContext()
        self.world = plant.world_frame()
        self.grasp_frame = plant.GetFrameByName("grasp_frame")
        self.spheres = spheres
        self._groups: dict[str, tuple[object, np.ndarray, list[int]]] = {}
        for k, sphere in enumerate(spheres):
            frame = plant.GetFrameByName(sphere.frame)
            entry = self._groups.setdefault(sphere.frame, (frame, [], []))
            entry[1].append(sphere.p_F)
            entry[2].append(k)
        self._groups = {name: (frame, np.array(points, float).T, index)
                        for name, (frame, points, index) in self._groups.items()}
        self._names = tuple(f"{s.frame}[{k}]" for k, s in enumerate(spheres))
        self._radii = np.array([s.radius_m for s in spheres])
        # The finger spheres: their rows, their columns in the grasp frame's group, which side, how far out.
        self._finger_rows = np.array([k for k, s in enumerate(spheres) if s.finger], dtype=int)
        self._finger_columns = [self._groups[spheres[k].frame][2].index(k) for k in self._finger_rows]
        self._finger_sides = np.array([np.sign(spheres[k].p_F[0]) for k in self._finger_rows])
        self._finger_outside = np.array([spheres[k].p_F[0] for k in self._finger_rows]) \
            - self._finger_sides * STROKE_M / 2
        self._long_links = np.array([s.frame in ("upper_arm_link", "forearm_link") for s in spheres])
        self._links = np.array([not s.gripper and s.radius_m > 0 for s in spheres])   # the arm's own spheres
        self._p_G = np.array([s.p_F if s.gripper else (np.nan,) * 3 for s in spheres], float)
        # What can meet when the arm folds: the gripper and the long links (checked on their collision
        # geometry, `LINK_CAPSULES` and `GRIPPER_BOXES`); the wrist's own links and the upper arm or the
        # forearm's elbow end, and both and the shoulder (on the spheres).
        gripper = [k for k, s in enumerate(spheres) if s.gripper and s.radius_m > 0]
        wrist = [k for k, s in enumerate(spheres) if s.frame in ("wrist_2_link", "wrist_3_link")]
        upper = [k for k, s in enumerate(spheres) if s.frame == "upper_arm_link"]
        elbow_end = [k for k, s in enumerate(spheres) if s.frame == "forearm_link" and s.p_F[0] > -0.25]
        pairs = [(a, b) for a in wrist for b in upper + elbow_end]
        self._self_pairs = (np.array([a for a, _ in pairs], dtype=np.int64),
                            np.array([b for _, b in pairs], dtype=np.int64))
        self._near_shoulder = np.array(gripper + wrist, dtype=np.int64)
        actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
        self.effort_limits = np.array([a.effort_limit() for a in actuators])
        self.lower = plant.GetPositionLowerLimits()
        self.upper = plant.GetPositionUpperLimits()
        self.velocity_limits = plant.GetVelocityUpperLimits()
        self._geometry_points = _geometry_points(spheres)
        self._chain = _dh_chain(self, *self._geometry_points)
        self._geometry = _geometry_layout(len(spheres) + 1)
        self._X_6G = _grasp_frame_in_tool0(self, self._chain[0])
        P = len(spheres)
        self._open_chain = (self._chain[0], self._X_6G, np.ascontiguousarray(self._chain[1][:P]),
                            np.ascontiguousarray(self._chain[2][:P]), self._p_G)

    @classmethod
    def for_scenario(cls, scenario: Scenario) -> ArmModel:
        from handover_drake.station import make_arm_control_plant
        return cls(make_arm_control_plant(scenario))

    def snapshot(self, q: np.ndarray, v: np.ndarray, opening_m: float | None = None) -> ArmSnapshot:
        """Everything the policy needs at (q, v); `opening_m`: the fingers' opening (None: fully open). By the
        UR5e's closed-form kinematics (`_kinematics`, compiled: the controller asks at 500 Hz), within 1e-12 of
        the plant's (`snapshot_from_plant`, the reference)."""
        q, v = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float)
        X_W0, X_6G, joint, p_J, p_G = self.chain()
        p_J, p_G = place_fingers(p_J, p_G, X_6G, np.nan if opening_m is None else float(opening_m), *self.fingers())
        X_WG, J_G, bias_G, p_W, v_W, J, bias = _kinematics(q, v, X_W0, X_6G, joint, p_J)
        points = ControlPoints(self._names, p_W, v_W, J, bias, self._radii, p_G)
        return ArmSnapshot(q, v, X_WG, J_G @ v, J_G, bias_G, points)

    def fingers(self) -> tuple[np.ndarray, ...]:
        """What `place_fingers` reads: the finger spheres' rows, their sides (+1, -1) and how far out of the
        opening's half their centres sit, and the stroke; with `chain()` (fully open) the compiled step's
        arrays."""
        return (np.ascontiguousarray(self._finger_rows, dtype=np.int64), self._finger_sides, self._finger_outside,
                float(STROKE_M))

    @property
    def radii(self) -> np.ndarray:
        """The control spheres' radii (the last, between the pads, 0)."""
        return self._radii

    def chain(self) -> tuple[np.ndarray, ...]:
        """What `_kinematics` reads for the control spheres, the fingers fully open (`place_fingers` moves them):
        (X_W0 the DH base in W, X_6G the grasp frame in DH frame 6, each sphere's DH frame, its centre there,
        and its place in the grasp frame, NaN off the gripper)."""
        return self._open_chain

    def snapshot_from_plant(self, q: np.ndarray, v: np.ndarray, opening_m: float | None = None) -> ArmSnapshot:
        """`snapshot` through the plant (its Jacobians and Jdot v): the reference `snapshot` is held to."""
        plant, context, world, kV = self.plant, self.context, self.world, JacobianWrtVariable.kV
        plant.SetPositions(context, q)
        plant.SetVelocities(context, v)
        X_WG = plant.CalcRelativeTransform(context, world, self.grasp_frame).GetAsMatrix4()
        J_G = plant.CalcJacobianSpatialVelocity(context, kV, self.grasp_frame, np.zeros(3), world, world)
        bias = plant.CalcBiasSpatialAcceleration(context, kV, self.grasp_frame, np.zeros(3), world, world)
        bias_G = np.concatenate([bias.rotational(), bias.translational()])
        P, n = len(self.spheres), len(q)
        p_W, J_all, bias_all = np.zeros((P, 3)), np.zeros((P, 3, n)), np.zeros((P, 3))
        finger_x = None if opening_m is None else \
            self._finger_sides * min(opening_m, STROKE_M) / 2 + self._finger_outside
        for name, (frame, p_F, index) in self._groups.items():
            if finger_x is not None and name == self.grasp_frame.name():
                p_F = p_F.copy()
                p_F[0, self._finger_columns] = finger_x
            p_W[index] = plant.CalcPointsPositions(context, frame, p_F, world).T
            J_all[index] = plant.CalcJacobianTranslationalVelocity(context, kV, frame, p_F, world, world).reshape(
                len(index), 3, n)
            bias_all[index] = plant.CalcBiasTranslationalAcceleration(context, kV, frame, p_F, world, world).T
        p_G = self._p_G
        if finger_x is not None:
            p_G = p_G.copy()
            p_G[self._finger_rows, 0] = finger_x
        points = ControlPoints(self._names, p_W, J_all @ v, J_all, bias_all, self._radii, p_G)
        return ArmSnapshot(np.asarray(q, float), np.asarray(v, float), X_WG, J_G @ v, J_G, bias_G, points)

    def grasp_frame_motion(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(X_WG 4 x 4, spatial velocity [w, v] of the grasp frame): what the supervisor needs, without
        the Jacobians and spheres of a full `snapshot`."""
        plant, world = self.plant, self.world
        plant.SetPositions(self.context, q)
        plant.SetVelocities(self.context, v)
        X_WG = plant.CalcRelativeTransform(self.context, world, self.grasp_frame).GetAsMatrix4()
        V = self.grasp_frame.CalcSpatialVelocityInWorld(self.context)
        return X_WG, np.concatenate([V.rotational(), V.translational()])

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        self.plant.SetPositions(self.context, q)
        return self.plant.CalcMassMatrix(self.context)

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, vdot: np.ndarray) -> np.ndarray:
        """tau = M(q) vdot + C(q, v) v - tau_g(q), unclipped."""
        self.plant.SetPositions(self.context, q)
        self.plant.SetVelocities(self.context, v)
        forces = MultibodyForces(self.plant)
        self.plant.CalcForceElementsContribution(self.context, forces)
        return self.plant.CalcInverseDynamics(self.context, vdot, forces)

    def self_collision_free(self, q: np.ndarray, margin_m: float = 0.015) -> bool:
        """The gripper's boxes `margin_m` or more from the upper arm's and the forearm's capsules, and no
        sphere of the gripper or the wrist within `margin_m` of the shoulder, the upper arm or the forearm's
        elbow end (the UR5e folds its gripper into itself at large elbow angles). Through the plant; the
        planner checks many configurations at once (`self_collision_free_many`)."""
        return bool(self._free_of_itself(self._plant_points(q), margin_m)[0])

    def self_collision_free_many(self, Q: np.ndarray, margin_m: float = 0.015) -> np.ndarray:
        """`self_collision_free` for k rows of joint angles at once, (k,) bool (the planner's route checks)."""
        return self._free_of_itself(self._points_many(Q), margin_m)

    def links_above_many(self, Q: np.ndarray, z_m: float) -> np.ndarray:
        """`links_above` for k rows of joint angles at once, (k,) bool."""
        return self._above(self.sphere_positions_many(Q), z_m)

    def free_and_above_many(self, Q: np.ndarray, z_m: float, margin_m: float = 0.015) -> np.ndarray:
        """`self_collision_free_many` and `links_above_many` from one evaluation of the points."""
        p = self._points_many(Q)
        return self._free_of_itself(p, margin_m) & self._above(p, z_m)

    def gripper_gaps_many(self, Q: np.ndarray) -> np.ndarray:
        """(k, boxes, capsules): each of the gripper's boxes' distance from each long link's capsule (m; 0 where
        they overlap), for k rows of joint angles."""
        rows, half, ends, radii = self._geometry
        return _box_capsule_gaps(np.ascontiguousarray(self._points_many(Q)), rows, half, ends, radii)

    def obstacle_gaps_many(self, Q: np.ndarray, centres_W: np.ndarray, radii_m: np.ndarray) -> np.ndarray:
        """(k,): for k rows of joint angles, the smallest gap between the arm's own spheres (the links', not
        the gripper's) and the spheres `centres_W` (K, 3), `radii_m` (K,): the obstacles the controller keeps
        its spheres off (`rmp.policy`); inf with none."""
        centres = np.asarray(centres_W, float).reshape(-1, 3)
        if not len(centres):
            return np.full(len(Q), np.inf)
        p = self.sphere_positions_many(Q)[:, :len(self.spheres)][:, self._links]
        gaps = np.linalg.norm(p[:, :, None, :] - centres[None, None], axis=3) \
            - np.asarray(radii_m, float)[None, None] - self._radii[self._links][None, :, None]
        return gaps.reshape(len(Q), -1).min(axis=1)

    def _free_of_itself(self, p: np.ndarray, margin_m: float) -> np.ndarray:
        """(k,) on (k, points, 3) (`_points_many`'s layout): `self_collision_free`'s rule."""
        a, b = self._self_pairs
        rows, half, ends, radii = self._geometry
        return _free_of_itself(np.ascontiguousarray(p), self._radii, a, b, self._near_shoulder, len(self.spheres),
                               rows, half, ends, radii, float(margin_m))

    def _above(self, p: np.ndarray, z_m: float) -> np.ndarray:
        """(k,) on (k, P + 1, 3) sphere centres: `links_above`'s rule."""
        z = p[:, :len(self.spheres)][:, self._long_links, 2]
        return np.all(z - self._radii[self._long_links] >= z_m, axis=1)

    def sphere_positions_many(self, Q: np.ndarray) -> np.ndarray:
        """(k, P + 1, 3): the control spheres' centres for k rows of joint angles, the shoulder's origin
        last; by the UR5e's closed-form kinematics (`_dh_chain`), 1e-15 m from the plant's."""
        return self._points_many(Q)[:, :len(self.spheres) + 1]

    def _points_many(self, Q: np.ndarray) -> np.ndarray:
        """(k, points, 3): `sphere_positions_many`'s, then the self-collision geometry's points
        (`_geometry_points`)."""
        X_W0, joint, p_J = self._chain
        return points_many(Q, joint, p_J) @ X_W0[:3, :3].T + X_W0[:3, 3]

    def links_above(self, q: np.ndarray, z_m: float) -> bool:
        """The upper arm's and forearm's spheres above the plane z = `z_m` (the surface the base stands
        on): the UR5e reaches some poses with its upper arm swung down behind the base, through it."""
        return bool(self._above(self._plant_points(q), z_m)[0])

    def _plant_points(self, q: np.ndarray) -> np.ndarray:
        """(1, points, 3): `_points_many`'s points through the plant."""
        self.plant.SetPositions(self.context, q)
        return np.array([self.plant.CalcPointsPositions(self.context, self.plant.GetFrameByName(name),
                                                        p.reshape(3, 1), self.world)[:, 0]
                         for name, p in zip(*self._geometry_points)])[None]

    def sphere_positions(self, q: np.ndarray) -> np.ndarray:
        """(P, 3) centres of the control spheres at joint angles q."""
        self.plant.SetPositions(self.context, q)
        p_W = np.zeros((len(self.spheres), 3))
        for frame, p_F, index in self._groups.values():
            p_W[index] = self.plant.CalcPointsPositions(self.context, frame, p_F, self.world).T
        return p_W

    def grasp_pose(self, q: np.ndarray) -> np.ndarray:
        """X_WG (4 x 4) at joint angles q."""
        self.plant.SetPositions(self.context, q)
        return self.plant.CalcRelativeTransform(self.context, self.world, self.grasp_frame).GetAsMatrix4()


def _geometry_points(spheres: tuple[SphereOnLink, ...]) -> tuple[list[str], np.ndarray]:
    """The points the self-collision check follows, (frame names, points in them): the spheres' centres, the
    shoulder's origin, each capsule's two ends, and each gripper box's centre and the tips of its unit axes
    (`_geometry_layout` says which is where)."""
    frames = [*(s.frame for s in spheres), "shoulder_link"]
    points = [*(s.p_F for s in spheres), (0.0, 0.0, 0.0)]
    for capsule in LINK_CAPSULES:
        frames += [capsule.frame] * 2
        points += [capsule.a_F, capsule.b_F]
    for box in GRIPPER_BOXES:
        frames += ["grasp_frame"] * 4
        points += [box.centre_G, *(tuple(np.add(box.centre_G, axis)) for axis in np.eye(3))]
    return frames, np.array(points, float)


def _geometry_layout(first: int) -> tuple[np.ndarray, ...]:
    """Where `_geometry_points` puts the geometry, its points from row `first` on: (each box's first row,
    (boxes, 3) half extents, (capsules, 2) rows of the capsules' ends, their radii)."""
    ends = first + np.arange(2 * len(LINK_CAPSULES), dtype=np.int64).reshape(-1, 2)
    rows = first + 2 * len(LINK_CAPSULES) + 4 * np.arange(len(GRIPPER_BOXES), dtype=np.int64)
    return (rows, np.array([box.half_m for box in GRIPPER_BOXES], float), ends,
            np.array([capsule.radius_m for capsule in LINK_CAPSULES], float))


@numba.njit(cache=True)
def _point_box(x, c, U, h):   # pragma: no cover (compiled)
    """The distance from point x to the box at c with unit axes U (rows) and half extents h; 0 inside."""
    total = 0.0
    for i in range(3):
        d = abs((x[0] - c[0]) * U[i, 0] + (x[1] - c[1]) * U[i, 1] + (x[2] - c[2]) * U[i, 2]) - h[i]
        if d > 0.0:
            total += d * d
    return np.sqrt(total)


@numba.njit(cache=True)
def _box_segment(c, U, h, a, b, enough):   # pragma: no cover (compiled)
    """The distance from the box (c, U, h) to the segment a-b; any value over `enough` once it is clearly more.
    A point's distance to a convex set is convex along a line: golden-section search over the segment."""
    ab = b - a
    t = min(1.0, max(0.0, np.dot(c - a, ab) / max(np.dot(ab, ab), 1e-18)))
    reach = np.sqrt(h[0] ** 2 + h[1] ** 2 + h[2] ** 2)
    if np.linalg.norm(a + t * ab - c) - reach > enough:     # the box's bounding sphere clear of the segment
        return np.linalg.norm(a + t * ab - c) - reach
    lo, hi, g = 0.0, 1.0, 0.6180339887498949
    x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
    f1, f2 = _point_box(a + x1 * ab, c, U, h), _point_box(a + x2 * ab, c, U, h)
    for _ in range(36):                                    # 0.618^36: 3e-8 of a 0.43 m link
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - g * (hi - lo)
            f1 = _point_box(a + x1 * ab, c, U, h)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + g * (hi - lo)
            f2 = _point_box(a + x2 * ab, c, U, h)
    return min(f1, f2, _point_box(a, c, U, h), _point_box(b, c, U, h))


@numba.njit(cache=True)
def _box_axes(p_k, row, U):   # pragma: no cover (compiled)
    """The box whose centre is point `row` of one configuration's points `p_k`: its centre, and its unit axes
    (the next three points, the axes' tips) into the rows of U."""
    c = p_k[row]
    for i in range(3):
        U[i] = p_k[row + 1 + i] - c
    return c


@numba.njit(cache=True)
def _box_capsule_gaps(p, rows, half, ends, radii):   # pragma: no cover (compiled)
    """(k, boxes, capsules): each box's distance from each capsule, on `_points_many`'s points."""
    out = np.empty((p.shape[0], rows.shape[0], ends.shape[0]))
    U = np.empty((3, 3))
    for k in range(p.shape[0]):
        for m in range(rows.shape[0]):
            c = _box_axes(p[k], rows[m], U)
            for n in range(ends.shape[0]):
                out[k, m, n] = _box_segment(c, U, half[m], p[k, ends[n, 0]], p[k, ends[n, 1]], np.inf) - radii[n]
    return out


@numba.njit(cache=True)
def _free_of_itself(p, radii, a, b, near_shoulder, shoulder, rows, half, ends, capsule_radii,
                    margin_m):   # pragma: no cover (compiled)
    """(k,): every sphere pair (a, b) `margin_m` apart, every sphere of `near_shoulder` 8 cm plus that from the
    shoulder's origin (row `shoulder`), and every gripper box `margin_m` from every capsule."""
    free = np.ones(p.shape[0], np.bool_)
    U = np.empty((3, 3))
    for k in range(p.shape[0]):
        for n in range(a.shape[0]):
            i, j = a[n], b[n]
            gap = np.sqrt((p[k, i, 0] - p[k, j, 0]) ** 2 + (p[k, i, 1] - p[k, j, 1]) ** 2
                          + (p[k, i, 2] - p[k, j, 2]) ** 2) - radii[i] - radii[j]
            if not gap >= margin_m:
                free[k] = False
                break
        for i in near_shoulder:
            if not free[k]:
                break
            away = np.sqrt((p[k, i, 0] - p[k, shoulder, 0]) ** 2 + (p[k, i, 1] - p[k, shoulder, 1]) ** 2
                           + (p[k, i, 2] - p[k, shoulder, 2]) ** 2) - radii[i]
            if not away > 0.08 + margin_m:
                free[k] = False
        for m in range(rows.shape[0]):
            if not free[k]:
                break
            c = _box_axes(p[k], rows[m], U)
            for n in range(ends.shape[0]):
                enough = margin_m + capsule_radii[n]
                if not _box_segment(c, U, half[m], p[k, ends[n, 0]], p[k, ends[n, 1]], enough) >= enough:
                    free[k] = False
                    break
    return free


@numba.njit(cache=True)
def place_fingers(p_J, p_G, X_6G, opening_m, rows, sides, outside, stroke_m):   # pragma: no cover (compiled)
    """`ArmModel.chain(opening_m)`'s sphere centres (in their DH frames, in the grasp frame) from the fully
    open ones; NaN: fully open (the arrays themselves)."""
    if np.isnan(opening_m):
        return p_J, p_G
    p_J, p_G = p_J.copy(), p_G.copy()
    for m in range(len(rows)):
        k = rows[m]
        p_G[k, 0] = sides[m] * min(opening_m, stroke_m) / 2 + outside[m]
        for r in range(3):
            p_J[k, r] = p_G[k, 0] * X_6G[r, 0] + p_G[k, 1] * X_6G[r, 1] + p_G[k, 2] * X_6G[r, 2] + X_6G[r, 3]
    return p_J, p_G


@numba.njit(cache=True)
def _cross_into(out, a0, a1, a2, b0, b1, b2):   # pragma: no cover (compiled)
    out[0], out[1], out[2] = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True)
def _point(p, frame, z, o, z_dot, o_dot, v, Jp, p_dot, a):   # pragma: no cover (compiled)
    """A point p on DH frame `frame`: its Jacobian Jp (3, n), velocity and Jdot v, written in place."""
    c, d = np.empty(3), np.empty(3)
    Jp[:] = 0.0
    p_dot[:] = 0.0
    a[:] = 0.0
    for j in range(frame):
        _cross_into(c, z[j, 0], z[j, 1], z[j, 2], p[0] - o[j, 0], p[1] - o[j, 1], p[2] - o[j, 2])
        for r in range(3):
            Jp[r, j] = c[r]
            p_dot[r] += c[r] * v[j]
    for j in range(frame):
        _cross_into(c, z_dot[j, 0], z_dot[j, 1], z_dot[j, 2], p[0] - o[j, 0], p[1] - o[j, 1], p[2] - o[j, 2])
        _cross_into(d, z[j, 0], z[j, 1], z[j, 2], p_dot[0] - o_dot[j, 0], p_dot[1] - o_dot[j, 1],
                    p_dot[2] - o_dot[j, 2])
        for r in range(3):
            a[r] += (c[r] + d[r]) * v[j]


@numba.njit(cache=True)
def _kinematics(q, v, X_W0, X_6G, joint, p_J):   # pragma: no cover (compiled)
    """The grasp frame (X_WG, its spatial Jacobian [rotational; translational] and Jdot v) and the points
    `p_J` fixed in DH frames `joint` (positions, velocities, translational Jacobians, Jdot v), in W, at (q, v).
    Joint j turns about the z axis of DH frame j through its origin; a point on frame i moves with joints
    0..i-1: its Jacobian's column j is z_j x (p - o_j), and Jdot v = sum_j v_j (zdot_j x (p - o_j)
    + z_j x (pdot - odot_j)), with zdot_j = w_j x z_j (w_j, odot_j: frame j's angular and origin velocity)."""
    n = 6
    W = np.empty((n + 1, 4, 4))
    W[0] = X_W0
    for i in range(n):
        W[i + 1] = W[i] @ _dh_one(i, q[i])
    z, o = np.empty((n + 1, 3)), np.empty((n + 1, 3))
    for i in range(n + 1):
        for r in range(3):
            z[i, r], o[i, r] = W[i, r, 2], W[i, r, 3]
    omega, o_dot, z_dot, c = np.zeros((n + 1, 3)), np.zeros((n + 1, 3)), np.empty((n + 1, 3)), np.empty(3)
    for i in range(1, n + 1):
        for r in range(3):
            omega[i, r] = omega[i - 1, r] + z[i - 1, r] * v[i - 1]
        for j in range(i):
            _cross_into(c, z[j, 0], z[j, 1], z[j, 2], o[i, 0] - o[j, 0], o[i, 1] - o[j, 1], o[i, 2] - o[j, 2])
            for r in range(3):
                o_dot[i, r] += c[r] * v[j]
    for j in range(n + 1):
        _cross_into(z_dot[j], omega[j, 0], omega[j, 1], omega[j, 2], z[j, 0], z[j, 1], z[j, 2])
    X_WG = W[n] @ X_6G
    J_G, bias_G = np.zeros((6, n)), np.zeros(6)
    Jp, p_dot, a = np.empty((3, n)), np.empty(3), np.empty(3)
    _point(X_WG[:3, 3].copy(), n, z, o, z_dot, o_dot, v, Jp, p_dot, a)
    for j in range(n):
        for r in range(3):
            J_G[r, j] = z[j, r]
            bias_G[r] += z_dot[j, r] * v[j]
            J_G[3 + r, j] = Jp[r, j]
    bias_G[3:] = a
    count = len(joint)
    p_W, v_W, J, bias = np.empty((count, 3)), np.empty((count, 3)), np.empty((count, 3, n)), np.empty((count, 3))
    for m in range(count):
        F = W[joint[m]]
        for r in range(3):
            p_W[m, r] = F[r, 0] * p_J[m, 0] + F[r, 1] * p_J[m, 1] + F[r, 2] * p_J[m, 2] + F[r, 3]
        _point(p_W[m], joint[m], z, o, z_dot, o_dot, v, J[m], v_W[m], bias[m])
    return X_WG, J_G, bias_G, p_W, v_W, J, bias


def _grasp_frame_in_tool0(arm: ArmModel, X_W0: np.ndarray, tolerance_m: float = 1e-9) -> np.ndarray:
    """The grasp frame in DH frame 6 (tool0), from the plant at three configurations (a ValueError where it moves)."""
    plant, context = arm.plant, arm.context
    seen = []
    for q in np.random.default_rng(1).uniform(-np.pi, np.pi, (3, 6)):
        plant.SetPositions(context, q)
        X_WG = plant.CalcRelativeTransform(context, arm.world, arm.grasp_frame).GetAsMatrix4()
        seen.append(np.linalg.solve(X_W0 @ forward(q), X_WG))
    if not all(np.allclose(X, seen[0], atol=tolerance_m) for X in seen):
        raise ValueError("ArmModel: the grasp frame does not stay put in the UR5e's tool0 (ur5e_ik)")
    return seen[0]


def _dh_chain(arm: ArmModel, frames: list[str], p_F: np.ndarray, tolerance_m: float = 1e-9):
    """(X_W_base, the DH frame each point moves with, each point in that frame): the points `p_F` on
    `frames` by the closed-form kinematics (`ur5e_ik.frames_many`) for batches of configurations. A plant
    that is not the UR5e's DH chain (a point's offset changes with q) is a ValueError.

    Calibrated from the plant: tool0 is DH frame 6, so X_W_base = X_W_tool0(q) forward(q)^-1; a point on
    a frame that moves with joint i sits fixed in DH frame i, checked at three random configurations.
    """
    plant, context, world = arm.plant, arm.context, arm.world
    qs = np.random.default_rng(0).uniform(-np.pi, np.pi, (3, 6))
    tool0 = plant.GetFrameByName("tool0")
    X_W0 = []
    for q in qs:
        plant.SetPositions(context, q)
        X_W0.append(plant.CalcRelativeTransform(context, world, tool0).GetAsMatrix4() @ np.linalg.inv(forward(q)))
    if not all(np.allclose(X, X_W0[0], atol=tolerance_m) for X in X_W0):
        raise ValueError("ArmModel: tool0 does not follow the UR5e's DH table (ur5e_ik); is the plant a UR5e?")
    X_W0 = X_W0[0]
    chain = frames_many(qs)
    joints, points = [], []
    for name, p in zip(frames, p_F):
        frame = plant.GetFrameByName(name)
        seen = []
        for q in qs:
            plant.SetPositions(context, q)
            seen.append(plant.CalcPointsPositions(context, frame, p.reshape(3, 1), world)[:, 0])
        for i in range(7):                       # the DH frame in which the point stays put
            X_Wi = [X_W0 @ chain[k, i] for k in range(len(qs))]
            local = [np.linalg.solve(X, np.append(w, 1.0))[:3] for X, w in zip(X_Wi, seen)]
            if all(np.allclose(v, local[0], atol=tolerance_m) for v in local):
                joints.append(i)
                points.append(local[0])
                break
        else:
            raise ValueError(f"ArmModel: the frame {name!r} moves with no UR5e DH frame (ur5e_ik); "
                             "is the plant a UR5e?")
    return X_W0, np.array(joints), np.array(points)
