"""Where a person would hold the object: plausible hand poses (the paper uses GraspTTA).

The default sampler puts a simple hand (palm and fingers, `cograsp.hand_points`)
on the object: on the class's standard grasp area when the class is known and
the area is found, otherwise on thin graspable regions (2-5 cm across, the width a
hand wraps around). The palm faces the surface along its inward normal, the
fingers run along the object's long axis. Seeded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handover_drake.grasping.antipodal import antipodal_pairs

PALM_STANDOFF_M = 0.02


@dataclass(frozen=True)
class HandPose:
    X_WH: np.ndarray         # hand frame: z toward the object, x along the fingers
    contact_W: np.ndarray    # where the palm meets the object
    source: str              # "standard part" or "thin region"


def _hand_frame(contact: np.ndarray, normal: np.ndarray, long_axis: np.ndarray) -> np.ndarray:
    z = -normal / np.linalg.norm(normal)
    x = long_axis - (long_axis @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [0.0, 0.0, 1.0]) if abs(z[2]) < 0.9 else np.cross(z, [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, 0], X[:3, 1], X[:3, 2] = x, np.cross(z, x), z
    X[:3, 3] = contact + PALM_STANDOFF_M * normal / np.linalg.norm(normal)
    return X


def predict_hands(points: np.ndarray, normals: np.ndarray, rng: np.random.Generator, count: int = 6,
                  standard_region: np.ndarray | None = None, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> list[HandPose]:
    """`count` hand poses on the object (standard area if given as a point mask, else thin regions)."""
    centred = points - points.mean(axis=0)
    long_axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    if standard_region is not None and standard_region.sum() >= 5:
        candidates, source = np.nonzero(standard_region)[0], "standard part"
    else:
        pairs = antipodal_pairs(points, normals, rng, samples=min(200, len(points)), friction=1.0)
        thin = [i for i, j, _ in pairs if 0.02 <= np.linalg.norm(points[j] - points[i]) <= 0.05]
        candidates, source = np.array(thin or range(len(points))), "thin region" if thin else "anywhere"
    # People do not grasp from below the table: keep contacts whose normal is not pointing down.
    upward = candidates[normals[candidates] @ up > -0.3]
    candidates = upward if len(upward) else candidates
    picks = rng.choice(candidates, size=min(count, len(candidates)), replace=False)
    return [HandPose(_hand_frame(points[i], normals[i], long_axis), points[i].copy(), source) for i in picks]
