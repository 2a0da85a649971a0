"""Optional open-vocabulary text-to-box backend: OWL-ViT / OWLv2 / Grounding DINO via transformers.

`OpenVocabularyDetector` asks an `AutoModelForZeroShotObjectDetection` (weights from a
local folder or hub id; offline, a folder) for boxes of the query text, then maps
each box to the segmented instance it covers best, so Algorithm 1 still works with
masks. Same interface as the default `CatalogDetector` (`knows`, `describe`, `detect`); it knows every
word, so an object no catalog names is found by its text.
"""

from __future__ import annotations

import numpy as np

from handover_drake.perception.detector import Detection
from handover_drake.perception.segmentation import Segmentation


def box_iou(a, b) -> float:
    u0, v0 = max(a[0], b[0]), max(a[1], b[1])
    u1, v1 = min(a[2], b[2]), min(a[3], b[3])
    inter = max(u1 - u0, 0) * max(v1 - v0, 0)
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return float(inter / union) if union > 0 else 0.0


class OpenVocabularyDetector:
    """Zero-shot boxes for a text query, matched to instances (IoU >= `min_iou`)."""

    def __init__(self, model: str, threshold: float = 0.1, min_iou: float = 0.3):
        import torch
        from transformers import AutoImageProcessor, AutoModelForZeroShotObjectDetection, AutoTokenizer
        try:
            self._model = AutoModelForZeroShotObjectDetection.from_pretrained(model).eval()
            self._images = AutoImageProcessor.from_pretrained(model)
            self._tokenizer = AutoTokenizer.from_pretrained(model)
        except OSError as error:
            raise RuntimeError(f"open-vocabulary detector {model!r} not found (a local folder, or a hub id "
                               f"with network access): {error}") from None
        self._torch = torch
        self.catalog = None             # the templates of parts: the shipped classes'
        self._threshold = threshold
        self._min_iou = min_iou

    def boxes(self, rgb: np.ndarray, text: str) -> list[tuple[tuple[int, int, int, int], float]]:
        """(box, score) pairs above the threshold, in image pixels."""
        height, width = rgb.shape[:2]
        pixels = self._images(images=np.ascontiguousarray(rgb[..., :3]), return_tensors="pt")["pixel_values"]
        tokens = self._tokenizer([text], padding="max_length", max_length=16, truncation=True, return_tensors="pt")
        with self._torch.no_grad():
            output = self._model(input_ids=tokens["input_ids"], attention_mask=tokens["attention_mask"],
                                 pixel_values=pixels)
        scores = self._torch.sigmoid(output.logits[0].max(dim=-1).values).numpy()
        cx, cy, w, h = output.pred_boxes[0].numpy().T
        found = []
        for k in np.nonzero(scores >= self._threshold)[0]:
            box = (int((cx[k] - w[k] / 2) * width), int((cy[k] - h[k] / 2) * height),
                   int(np.ceil((cx[k] + w[k] / 2) * width)), int(np.ceil((cy[k] + h[k] / 2) * height)))
            found.append((box, float(scores[k])))
        return found

    def knows(self, text: str) -> bool:
        """Any words: an open vocabulary scores every instance by the text, catalog word or not."""
        return True

    def describe(self, segmentation: Segmentation) -> list[dict]:
        return [{"probabilities": {}, "colours": {}, "area": float(i.area_px)} for i in segmentation.instances]

    def detect(self, segmentation: Segmentation, text: str, descriptions=None) -> list[Detection]:
        if segmentation.image is None or not segmentation.instances:
            return []
        best: dict[int, Detection] = {}
        for box, score in self.boxes(segmentation.image, text):
            overlaps = [box_iou(box, inst.box) for inst in segmentation.instances]
            k = int(np.argmax(overlaps))
            if overlaps[k] >= self._min_iou and (k not in best or score > best[k].score):
                best[k] = Detection(k, segmentation.instances[k].box, text, score, score, 1.0, 1.0, 1.0)
        return sorted(best.values(), key=lambda d: -d.score)
