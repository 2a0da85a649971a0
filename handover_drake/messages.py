"""The values that travel on the Diagram's abstract ports (small frozen dataclasses)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Holder = Literal["human", "robot"]


def shared_when_copied(cls):
    """A frozen message that copies share (`copy.copy` and `copy.deepcopy` give the message itself): Drake's
    abstract values clone what they hold by `deepcopy`, the latching shells' whole state at every periodic
    update (the selector's latched segmentation and selection, 2.7 ms a copy at 10 Hz; the supervisor's
    state at 100 Hz), and nothing here changes a message after it is made: a new one replaces it."""
    cls.__copy__ = lambda self: self
    cls.__deepcopy__ = lambda self, memo: self
    return cls


@shared_when_copied
@dataclass(frozen=True)
class ParsedCommand:
    """What the person asked for; None where the command does not say, with the reason."""

    text: str
    object: str | None
    part: str | None = None
    holder: Holder | None = None
    reason: str = ""          # why a field is None, for the person and the log

    def as_dict(self) -> dict:
        return {"object": self.object, "part": self.part, "holder": self.holder}


@shared_when_copied
@dataclass(frozen=True)
class Candidate:
    """One candidate object of a selection, with how it scored."""

    instance: int
    box: tuple[int, int, int, int]
    label: str | None            # detected class (None in gaze-only selection)
    detector_score: float        # text-to-box score (1 when no name was given)
    gaze_mass: float             # heatmap mass inside the candidate's mask (Algorithm 1, line 2)
    gaze_box_mass: float         # the same inside its box, as the paper computes it


@shared_when_copied
@dataclass(frozen=True)
class Selection:
    """Algorithm 1's result: the object, the region the robot may grasp, and why.

    Masks are (H, W) bool arrays of the latched camera frame; boxes are
    (u0, v0, u1, v1) half-open. `allowed_mask` is the part (holder robot), the
    object minus the part (holder human) or the whole object (no part).
    """

    ok: bool
    reason: str
    object_label: str | None = None
    object_instance: int | None = None
    object_mask: np.ndarray | None = None
    object_box: tuple[int, int, int, int] | None = None
    part: str | None = None
    part_mask: np.ndarray | None = None
    part_box: tuple[int, int, int, int] | None = None
    holder: Holder | None = None
    allowed_mask: np.ndarray | None = None
    allowed_box: tuple[int, int, int, int] | None = None
    candidates: tuple[Candidate, ...] = ()
    used_gaze: bool = False
    used_words: bool = False
    flags: tuple[str, ...] = ()          # e.g. "heatmap flat: words alone", "part not found"
    compute_s: float = 0.0               # wall time of Algorithm 1 on this request
    object_fit: object | None = None     # the class template fitted to the object (perception.parts.
                                         # ObjectFrameFit): the planner reuses it rather than fit again
    attempt: int = 0                     # the supervisor's attempt this frame was looked at for (0: the first)
    shape_class: str | None = None       # an object of no known class: the known class whose shape completes
                                         # it (fitted within the prior's error), never its identity or parts


@shared_when_copied
@dataclass(frozen=True)
class Obstacle:
    """A sphere the arm keeps clear of: part of the person ("person") or an object on the table ("object")."""

    centre_W: np.ndarray
    radius_m: float
    kind: Literal["person", "object"] = "object"
    name: str = ""


@shared_when_copied
@dataclass(frozen=True)
class Grasp:
    """A robot grasp as Contact-GraspNet writes it, and as the gripper pose X_WG."""

    X_WG: np.ndarray            # 4 x 4: x closing direction, z approach, origin between the pads
    width_m: float
    contact_W: np.ndarray
    approach_W: np.ndarray
    baseline_W: np.ndarray
    score: float                # the score it won by (quality, or CoGrasp's C)
    q: np.ndarray | None = None  # the arm configuration that reaches it (closed-form IK)
    grip_force_n: float | None = None  # each pad's squeeze (`grasping/grip_force.py`); None: the gripper's limit
    opening_m: float | None = None     # how far the fingers open for the approach; None: fully (85 mm)
    twist_ratio: float | None = None   # the weight's twist about the closing axis over what the pads resist
    load_ratio: float | None = None    # the load (weight, lift) over what the pads' patches resist (`grasp_quality`)
    engagement: float | None = None    # how much of the pads' depth the object fills, 0..1 (`grasp_quality`)
    arm_gap_m: float | None = None     # the arm's own spheres off the scene's obstacle spheres at the pre-grasp
                                       # and the grasp, at least (`planner.arm_gap`); None: no obstacles checked


@shared_when_copied
@dataclass(frozen=True)
class GraspResult:
    """Algorithm 2's result: the chosen grasp, the runners-up, predicted hands; or why none."""

    ok: bool
    reason: str
    grasp: Grasp | None = None
    runners_up: tuple[Grasp, ...] = ()
    hands: tuple[np.ndarray, ...] = ()          # X_WH of predicted human hands (for display)
    setting: str = ""                           # "robot part", "human part" or "none"
    candidates: int = 0                          # antipodal candidates before preferences
    feasible: int = 0                            # after preferences and reachability
    timing_s: dict = field(default_factory=dict)
    person_point_W: np.ndarray | None = None    # where the person will hold the object (faces them at handover)
    obstacles: tuple[Obstacle, ...] = ()         # the rest of the scene as spheres, for the motion
    pending: bool = False                        # no request yet (not a failure)
    attempt: int = 0                             # the selection's attempt it was planned for
