"""Simulated participants: where a person looks on the monitor, and what a gaze tracker makes of it.

Pure numpy, seeded. The person fixates the target object (preferring the part
they mean to hold: the paper found people look at the region they intend to
grasp), re-fixates every few hundred milliseconds, jitters, and now and then
glances at another object. The true ray runs from their true head position (the
calibration plus a small sway) to the fixated monitor point. What the pipeline
receives is the *estimated* ray: head direction and eye gaze are corrupted
separately, then combined as the estimator does (Eq. 1), and the head position is
the calibrated one, as in the paper. The monitor shows the live gaze point (the
paper's "bright dot"), so a person who sees the dot off their object aims a
little the other way; `feedback_gain_per_s` sets how fast (0: no feedback).

Error magnitudes, grounded in published numbers:
* appearance-based eye gaze: about 4-5 degrees mean angular error person-
  independently (Zhang et al., "It's written all over your face: full-face
  appearance-based gaze estimation", CVPRW 2017: 4.8 deg on MPIIFaceGaze;
  Zhang et al., "MPIIGaze", TPAMI 2019: 4.5-6 deg), much of it a per-person bias
  that persists across a session;
* head pose from face landmarks: about 3-4 degrees mean error (e.g. Fanelli et
  al., Biwi Kinect Head Pose, IJCV 2013; landmark-based methods report 3-5 deg);
* fixational eye movements and microsaccades: well under 1 degree; re-fixations
  every 200-400 ms (Rayner, Psychological Bulletin 1998).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from handover_drake.perception.face_gaze import combine_gaze, unit
from handover_drake.perception.gaze import MonitorGeometry

UTTERANCE_S = 3.0          # how long the simulated person speaks their request, s (gaze streams meanwhile)


@dataclass(frozen=True)
class ParticipantProfile:
    """How one simulated person looks, and how well a tracker sees it."""

    name: str
    gaze_error_deg: float = 4.5        # mean angular error of the eye-gaze estimate (degrees)
    bias_share: float = 0.6            # share of that error that is a constant per-session bias
    head_error_deg: float = 3.5        # mean angular error of the head-direction estimate, per frame
    head_follow: float = 0.6           # fraction of a gaze shift the head turns with
    head_sway_m: float = 0.01          # true head position vs its calibration (std per axis)
    fixation_jitter_px: float = 3.0    # fixational eye movement (std per frame)
    refixation_s: float = 0.3          # mean time between re-fixations within the object
    glance_rate_hz: float = 0.25       # glances at other objects
    glance_duration_s: float = 0.25
    part_preference: float = 0.7       # chance a fixation lands on the part the person means to hold
    feedback_gain_per_s: float = 1.5   # how fast they steer the live gaze dot onto what they look at
    max_correction_px: float = 120.0   # how far they will aim off their fixation to do so

    def with_error(self, gaze_error_deg: float) -> "ParticipantProfile":
        """The same person with a fixed angular gaze error (the CLI's --noise-deg)."""
        return dataclasses.replace(self, gaze_error_deg=gaze_error_deg)


# Three people within the published ranges: a steady one, a good one, a restless one.
PARTICIPANTS = (
    ParticipantProfile("participant_1", gaze_error_deg=4.5, head_follow=0.6, glance_rate_hz=0.25),
    ParticipantProfile("participant_2", gaze_error_deg=4.0, head_follow=0.75, glance_rate_hz=0.15,
                       part_preference=0.6),
    ParticipantProfile("participant_3", gaze_error_deg=5.0, head_follow=0.6, glance_rate_hz=0.35,
                       fixation_jitter_px=4.0, part_preference=0.8),
)


@dataclass(frozen=True)
class FixationTargets:
    """What the simulated person knows about the monitor image (ground truth, evaluation only)."""

    target_pixels: np.ndarray            # (N, 2) (u, v) of the target object's visible pixels
    part_pixels: np.ndarray | None       # (M, 2) of the part they mean to hold, if any
    other_centroids: np.ndarray          # (K, 2) centres of the other objects, for glances


def _tangent_basis(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to v: e1 horizontal (z up), e2 completing the frame."""
    e1 = np.cross(np.array([0.0, 0.0, 1.0]), v)
    if np.linalg.norm(e1) < 1e-9:
        e1 = np.cross(np.array([0.0, 1.0, 0.0]), v)
    e1 = unit(e1)
    return e1, unit(np.cross(v, e1))


def perturb(v: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    """Turn a unit vector by small angles (horizontal, vertical) about its tangent axes."""
    e1, e2 = _tangent_basis(v)
    return unit(v + np.tan(angles_rad[0]) * e1 + np.tan(angles_rad[1]) * e2)


def slerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    angle = np.arccos(np.clip(a @ b, -1.0, 1.0))
    if angle < 1e-9:
        return a.copy()
    return unit((np.sin((1 - t) * angle) * a + np.sin(t * angle) * b) / np.sin(angle))


def _pick_fixation(rng: np.random.Generator, region: np.ndarray) -> np.ndarray:
    """A fixation on a region: near its centre (std a quarter of its extent), snapped onto it."""
    centre = region.mean(axis=0)
    spread = 0.25 * (region.max(axis=0) - region.min(axis=0) + 1.0)
    wish = centre + rng.normal(0.0, 1.0, 2) * spread
    return region[np.argmin(np.sum((region - wish) ** 2, axis=1))].astype(float)


class GazeSimulator:
    """One participant's gaze stream on one target: frame k -> (estimated V_u, calibrated head).

    Everything is drawn from ``default_rng(seed)`` when the simulator is made, for
    ``max_frames`` frames, so a frame's sample does not depend on which frames
    were asked for before (Drake may evaluate outputs in any order).
    """

    def __init__(self, profile: ParticipantProfile, monitor: MonitorGeometry, image_size: tuple[int, int],
                 head_position, targets: FixationTargets, alpha: float = 0.3, rate_hz: float = 30.0,
                 seed: int = 0, max_frames: int = 900):
        if len(targets.target_pixels) == 0:
            raise ValueError("the target is not visible on the monitor: no pixels to look at")
        self.profile, self.monitor, self.image_size = profile, monitor, image_size
        self.head_calibrated = np.asarray(head_position, float)
        self.alpha, self.rate_hz = alpha, rate_hz
        rng = np.random.default_rng(seed)
        # A mean angular error e of an isotropic 2D Gaussian error has per-axis std e / sqrt(pi / 2).
        error = np.radians(profile.gaze_error_deg) / np.sqrt(np.pi / 2)
        bias_std = error * profile.bias_share
        noise_std = error * np.sqrt(max(1.0 - profile.bias_share ** 2, 0.0))
        self.head_true = self.head_calibrated + rng.normal(0.0, profile.head_sway_m, 3)
        self._bias = rng.normal(0.0, bias_std, 2)
        self._eye_noise = rng.normal(0.0, noise_std, (max_frames, 2))
        self._head_noise = rng.normal(0.0, np.radians(profile.head_error_deg) / np.sqrt(np.pi / 2), (max_frames, 2))
        self._fixations, self._on_target = self._schedule(rng, targets, max_frames)
        self._straight_ahead = unit(monitor.point(0.5, 0.5) - self.head_true)

    def _schedule(self, rng: np.random.Generator, targets: FixationTargets,
                  frames: int) -> tuple[np.ndarray, np.ndarray]:
        p, dt = self.profile, 1.0 / self.rate_hz
        regions = [targets.target_pixels]
        if targets.part_pixels is not None and len(targets.part_pixels):
            regions.append(targets.part_pixels)
        fixations, on_target = np.zeros((frames, 2)), np.ones(frames, bool)
        current, hold, glance_left = None, 0.0, 0.0
        for k in range(frames):
            if glance_left > 0.0:
                glance_left -= dt
            elif len(targets.other_centroids) and rng.random() < p.glance_rate_hz * dt:
                glance_left = p.glance_duration_s
                current = targets.other_centroids[rng.integers(len(targets.other_centroids))].astype(float)
                hold = p.glance_duration_s
            if current is None or hold <= 0.0:
                use_part = len(regions) > 1 and rng.random() < p.part_preference
                current = _pick_fixation(rng, regions[1] if use_part else regions[0])
                hold = rng.exponential(p.refixation_s)
            hold -= dt
            on_target[k] = glance_left <= 0.0
            fixations[k] = current + rng.normal(0.0, p.fixation_jitter_px, 2)
        return fixations, on_target

    @staticmethod
    def initial_aim() -> np.ndarray:
        """The person's aim offset (px) before they have seen the gaze dot."""
        return np.zeros(2)

    def frame(self, k: int, aim_px: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Estimated gaze direction V_u and the calibrated head position at frame k."""
        k = int(np.clip(k, 0, len(self._fixations) - 1))
        u, v = self._fixations[k] + (0.0 if aim_px is None else np.asarray(aim_px))
        point = self.monitor.point_of_pixel(u, v, self.image_size)
        true_gaze = unit(point - self.head_true)
        true_head = slerp(self._straight_ahead, true_gaze, self.profile.head_follow)
        v_eye = perturb(true_gaze, self._bias + self._eye_noise[k])
        v_head = perturb(true_head, self._head_noise[k])
        return combine_gaze(v_head, v_eye, self.alpha), self.head_calibrated.copy()

    def correct_aim(self, aim_px: np.ndarray, k: int, displayed_px) -> np.ndarray:
        """After frame k, steer the aim so the displayed gaze dot moves onto the fixation."""
        k = int(np.clip(k, 0, len(self._fixations) - 1))
        displayed = np.asarray(displayed_px, float)
        if not self._on_target[k] or not np.all(np.isfinite(displayed)):
            return np.asarray(aim_px, float)
        error = self._fixations[k] - displayed
        step = self.profile.feedback_gain_per_s / self.rate_hz * error
        limit = self.profile.max_correction_px
        return np.clip(np.asarray(aim_px, float) + step, -limit, limit)
