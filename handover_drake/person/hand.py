"""The simulated person's hand at the handover (evaluation: it may read ground truth).

The hand waits at `rest_W` until the object it asked for is presented: moved at least `min_moved_m`
from where it rested, the part it wants `min_height_m` up, and still (slower than `settled_speed_m_s`
for `settled_s`) within `reach_m` of it. It then
reaches for the point it wants to hold (the part it asked for, in the object frame),
takes hold when within `grip_tolerance_m`, and pulls back toward rest. Holding is a
bounded spatial force on the object (a PD to where the hand carries it, plus its
weight): stiff while the robot still grips (the robot feels the pull), gentle once
the gripper has opened (the object alone is light). A person who is not `willing`
never reaches. The hand, forearm and body are spheres the robot keeps clear of.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from handover_drake.messages import Obstacle
from handover_drake.scenario import PERSON_XYZ, Scenario
from handover_drake.rmp.leaves import rotation_error


REST_FROM_PERSON_M = (0.0, -0.25, -0.10)        # the hand at rest, from the person's front (`PERSON_XYZ`)
SHOULDER_FROM_PERSON_M = (0.0, 0.0, 0.20)
BODY_FROM_PERSON_M = (0.0, 0.15, 0.0)


def _from_person(offset, person_xyz=PERSON_XYZ) -> tuple[float, float, float]:
    return tuple(round(float(p + o), 9) for p, o in zip(person_xyz, offset))


@dataclass(frozen=True)
class HandConfig:
    rest_W: tuple[float, float, float] = _from_person(REST_FROM_PERSON_M)
    shoulder_W: tuple[float, float, float] = _from_person(SHOULDER_FROM_PERSON_M)
    body_W: tuple[float, float, float] = _from_person(BODY_FROM_PERSON_M)
    body_radius_m: float = 0.18
    willing: bool = True
    reach_m: float = 0.6                     # how far from rest the part it wants may be
    min_height_m: float = 0.10               # presented: the part it wants held up off the table
    min_moved_m: float = 0.05                # ... and the object this far from where it rested (a standing
                                             # spray bottle's trigger is 0.2 m up on the table; a tall
                                             # drill may be presented no higher than it stood)
    settled_speed_m_s: float = 0.05          # held out about still (a heavy object sways a little)
    settled_s: float = 0.4
    reach_speed_m_s: float = 0.35
    grip_tolerance_m: float = 0.012
    pull_speed_m_s: float = 0.08
    pull_m: float = 0.12
    stiffness_n_per_m: float = 1500.0       # while the robot still grips
    gentle_rate_per_s2: float = 400.0        # once it has let go: stiffness = mass x this
    max_force_n: float = 40.0
    rotational_rate_per_s2: float = 400.0


def hand_config(scenario: Scenario, **changes) -> HandConfig:
    """The hand of the scenario's person (`user.person_xyz`), with `changes` on top."""
    person = scenario.user.person_xyz
    return HandConfig(**{"rest_W": _from_person(REST_FROM_PERSON_M, person),
                         "shoulder_W": _from_person(SHOULDER_FROM_PERSON_M, person),
                         "body_W": _from_person(BODY_FROM_PERSON_M, person), **changes})


@dataclass(frozen=True)
class HandState:
    mode: str = "wait"                       # wait, reach, hold
    since_s: float = 0.0
    p_WH: np.ndarray = dataclasses.field(default_factory=lambda: np.array(HandConfig().rest_W))
    settled_since_s: float | None = None
    grip_W: np.ndarray | None = None         # where the hand took hold
    X_HO: np.ndarray | None = None           # the object in the hand, fixed at the grip


MODES = ("wait", "reach", "hold")


HAND_POSITION = slice(2, 5)      # p_WH in `state_to_vector`'s layout


def state_to_vector(s: HandState) -> np.ndarray:
    """[mode, since, p_WH (3), settled_since (nan: none), grip_W (3), X_HO (16)] (24 numbers)."""
    grip = s.grip_W if s.grip_W is not None else np.full(3, np.nan)
    X_HO = s.X_HO if s.X_HO is not None else np.full((4, 4), np.nan)
    settled = np.nan if s.settled_since_s is None else s.settled_since_s
    return np.concatenate([[MODES.index(s.mode), s.since_s], s.p_WH, [settled], grip, X_HO.ravel()])


def state_from_vector(x: np.ndarray) -> HandState:
    grip = None if np.isnan(x[6]) else x[6:9].copy()
    X_HO = None if np.isnan(x[9]) else x[9:25].reshape(4, 4).copy()
    return HandState(MODES[int(x[0])], float(x[1]), x[2:5].copy(), None if np.isnan(x[5]) else float(x[5]),
                     grip, X_HO)


class HandModel:
    """step() moves the hand; force() is what it applies to the object."""

    def __init__(self, config: HandConfig, p_O_hold: np.ndarray, mass_kg: float,
                 inertia_O: np.ndarray | None = None, com_O: np.ndarray | None = None,
                 rest_com_W: np.ndarray | None = None):
        """`inertia_O` (3 x 3, about the centre of mass, object axes) and `com_O`: the object's own
        (the person may know them); the hold acts at the centre of mass through that inertia, so it stays
        stable for light, slender objects too. `rest_com_W`: where the object's centre of mass rests on the
        table (None: anywhere on the table counts as resting, below `min_height_m`)."""
        self.config = config
        self.rest_com_W = None if rest_com_W is None else np.asarray(rest_com_W, float)
        self.p_O_hold = np.asarray(p_O_hold, float)
        self.mass_kg = mass_kg
        self.inertia_O = np.eye(3) * mass_kg * 0.04 ** 2 if inertia_O is None else np.asarray(inertia_O, float)
        self.com_O = np.zeros(3) if com_O is None else np.asarray(com_O, float)

    def initial_state(self) -> HandState:
        return HandState(p_WH=np.array(self.config.rest_W, float))

    def X_WH(self, state: HandState) -> np.ndarray:
        """The hand's pose: palm centre at p_WH, z from the person toward the hand (its approach)."""
        z = state.p_WH - np.array(self.config.shoulder_W)
        z /= max(np.linalg.norm(z), 1e-9)
        x = np.cross([0.0, 0.0, 1.0], z)
        x = x / np.linalg.norm(x) if np.linalg.norm(x) > 1e-6 else np.array([1.0, 0.0, 0.0])
        X = np.eye(4)
        X[:3, 0], X[:3, 1], X[:3, 2], X[:3, 3] = x, np.cross(z, x), z, state.p_WH
        return X

    def step(self, s: HandState, t: float, dt: float, X_WO: np.ndarray, v_WO: np.ndarray) -> HandState:
        c = self.config
        target = X_WO[:3, :3] @ self.p_O_hold + X_WO[:3, 3]
        if s.mode == "wait":
            near = np.linalg.norm(target - np.array(c.rest_W)) <= c.reach_m
            still = np.linalg.norm(v_WO) <= c.settled_speed_m_s
            moved = self.rest_com_W is None or \
                np.linalg.norm(X_WO[:3, :3] @ self.com_O + X_WO[:3, 3] - self.rest_com_W) >= c.min_moved_m
            if not (c.willing and near and still and moved and target[2] >= c.min_height_m):
                # Unchanged while it waits for nothing (most of an episode's 500 Hz steps): the same state.
                return s if s.settled_since_s is None else dataclasses.replace(s, settled_since_s=None)
            since = s.settled_since_s if s.settled_since_s is not None else t
            if t - since < c.settled_s:
                return dataclasses.replace(s, settled_since_s=since)
            return dataclasses.replace(s, mode="reach", since_s=t)
        if s.mode == "reach":
            gap = target - s.p_WH
            distance = np.linalg.norm(gap)
            if distance <= c.grip_tolerance_m:
                X_WH = self.X_WH(dataclasses.replace(s, p_WH=target))
                return dataclasses.replace(s, mode="hold", since_s=t, p_WH=target, grip_W=target.copy(),
                                           X_HO=np.linalg.inv(X_WH) @ X_WO)
            step = min(distance, c.reach_speed_m_s * dt)
            return dataclasses.replace(s, p_WH=s.p_WH + gap / distance * step)
        # hold: pull back toward rest, up to pull_m from where it took hold
        back = np.array(c.rest_W) - s.grip_W
        back /= max(np.linalg.norm(back), 1e-9)
        travelled = min(c.pull_m, c.pull_speed_m_s * (t - s.since_s))
        return dataclasses.replace(s, p_WH=s.grip_W + back * travelled)

    def force(self, s: HandState, X_WO: np.ndarray, V_WO: np.ndarray, robot_gripping: bool,
              gravity: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
        """(torque, force) in W on the object at its centre of mass (`com_O`); zero unless holding.

        `V_WO` is the spatial velocity of the object frame's origin [w, v]."""
        if s.mode != "hold" or s.X_HO is None:
            return np.zeros(3), np.zeros(3)
        c = self.config
        X_WO_desired = self.X_WH(s) @ s.X_HO
        R = X_WO[:3, :3]
        w = V_WO[:3]
        v = V_WO[3:] + np.cross(w, R @ self.com_O)               # of the centre of mass
        p, p_desired = X_WO[:3, :3] @ self.com_O + X_WO[:3, 3], X_WO_desired[:3, :3] @ self.com_O + X_WO_desired[:3, 3]
        k = c.stiffness_n_per_m if robot_gripping else self.mass_kg * c.gentle_rate_per_s2
        d = 2.0 * np.sqrt(k * self.mass_kg)
        force = k * (p_desired - p) - d * v
        norm = np.linalg.norm(force)
        if norm > c.max_force_n:
            force *= c.max_force_n / norm
        force = force + np.array([0.0, 0.0, self.mass_kg * gravity])
        rate = c.rotational_rate_per_s2
        inertia_W = R @ self.inertia_O @ R.T
        torque = inertia_W @ (rate * rotation_error(X_WO_desired[:3, :3], R) - 2.0 * np.sqrt(rate) * w)
        return torque, force

    def obstacles(self, s: HandState) -> tuple[Obstacle, ...]:
        """The hand, the forearm (two spheres toward the shoulder) and the body."""
        c = self.config
        shoulder = np.array(c.shoulder_W)
        spheres = [Obstacle(s.p_WH.copy(), 0.06, "person", "hand")]
        for f, name in ((0.35, "forearm"), (0.7, "upper arm")):
            spheres.append(Obstacle(s.p_WH + f * (shoulder - s.p_WH), 0.06, "person", name))
        spheres.append(Obstacle(np.array(c.body_W), c.body_radius_m, "person", "body"))
        return tuple(spheres)


def presented_candidate(models, X_WOs, p_W_gripper: np.ndarray) -> int:
    """Of a hand's candidate objects (`HandModel`s and their poses), the one a person waiting for whatever
    is presented watches: the object moved from its rest nearest the gripper (none moved: the first)."""
    best, best_distance = 0, np.inf
    for k, (model, X_WO) in enumerate(zip(models, X_WOs)):
        com = X_WO[:3, :3] @ model.com_O + X_WO[:3, 3]
        moved = model.rest_com_W is None or np.linalg.norm(com - model.rest_com_W) >= model.config.min_moved_m
        distance = np.linalg.norm(com - p_W_gripper)
        if moved and distance < best_distance:
            best, best_distance = k, distance
    return best
