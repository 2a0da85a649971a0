"""Optional learned backends for Algorithm 2, with weights from a path.

* `TorchGraspScorer`: re-scores antipodal candidates (the paper uses
  Contact-GraspNet); the module maps (1, G, 10) candidate features (contact
  relative to the cloud's centre, approach, baseline, width; metres) to (1, G)
  scores.
* `TorchHandPredictor`: predicts human hands (the paper uses GraspTTA); the module
  maps a (1, N, 3) cloud, centred and scaled to unit radius, to (1, K, 6) hands:
  palm position (same normalised frame) and approach direction.

Either takes a state dict plus the `model` it belongs to, or an exported program
(`torch.export.save`, a ``.pt2`` file). A missing file is a clear error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from handover_drake.grasping.antipodal import GraspCandidate
from handover_drake.grasping.hands import HandPose, _hand_frame


def _load(weights: str | Path, model):
    import torch
    path = Path(weights)
    if not path.is_file():
        raise FileNotFoundError(f"network weights not found: {path}")
    if model is None:
        return torch.export.load(str(path)).module()
    model.load_state_dict(torch.load(str(path), map_location="cpu", weights_only=True))
    return model.eval()


def candidate_features(candidates: list[GraspCandidate], centre: np.ndarray) -> np.ndarray:
    return np.array([np.concatenate([c.contact_W - centre, c.approach_W, c.baseline_W, [c.width_m]])
                     for c in candidates], dtype=np.float32)


class TorchGraspScorer:
    def __init__(self, weights: str | Path, model=None):
        import torch
        self._torch, self._model = torch, _load(weights, model)

    def __call__(self, candidates: list[GraspCandidate], points: np.ndarray) -> np.ndarray:
        features = self._torch.from_numpy(candidate_features(candidates, points.mean(axis=0)))[None]
        with self._torch.no_grad():
            return self._model(features)[0].numpy().astype(float)


class TorchHandPredictor:
    def __init__(self, weights: str | Path, model=None, points_in: int = 512):
        import torch
        self._torch, self._model, self._n = torch, _load(weights, model), points_in

    def __call__(self, points: np.ndarray, normals: np.ndarray, rng: np.random.Generator, count: int = 6,
                 standard_region=None) -> list[HandPose]:
        chosen = points[rng.choice(len(points), self._n, replace=len(points) < self._n)]
        centre = chosen.mean(axis=0)
        scale = max(float(np.linalg.norm(chosen - centre, axis=1).max()), 1e-6)
        tensor = self._torch.from_numpy(((chosen - centre) / scale).astype(np.float32))[None]
        with self._torch.no_grad():
            hands = self._model(tensor)[0].numpy().astype(float)[:count]
        long_axis = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2][0]
        poses = []
        for row in hands:
            palm = row[:3] * scale + centre
            approach = row[3:6] / max(np.linalg.norm(row[3:6]), 1e-9)
            poses.append(HandPose(_hand_frame(palm, -approach, long_axis), palm, "network"))
        return poses
