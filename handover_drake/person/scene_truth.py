"""Ground truth of what the wrist camera shows: each object's mask, box and part masks.

Evaluation only (and for the simulated person, who knows what they want):
read from the label image, which perception and planning never see.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handover_drake.images import label_array, rgb_array
from handover_drake.perception.segmentation import mask_box


@dataclass(frozen=True)
class ObjectTruth:
    """One placed object as the camera sees it."""

    name: str
    class_name: str
    colour: str
    mask: np.ndarray                   # (H, W) bool, all its parts
    box: tuple[int, int, int, int]     # (u0, v0, u1, v1) half-open
    part_masks: dict[str, np.ndarray]

    @property
    def pixels(self) -> np.ndarray:
        """(N, 2) (u, v) of its visible pixels."""
        v, u = np.nonzero(self.mask)
        return np.column_stack([u, v])

    def part_pixels(self, part: str | None) -> np.ndarray | None:
        if part is None or part not in self.part_masks or not self.part_masks[part].any():
            return None
        v, u = np.nonzero(self.part_masks[part])
        return np.column_stack([u, v])

    @property
    def centroid(self) -> np.ndarray:
        return self.pixels.mean(axis=0)


def objects_in_view(station, labels: np.ndarray) -> list[ObjectTruth]:
    """The station's objects that the label image shows, with masks and boxes."""
    truths = []
    for obj in station.objects:
        part_masks = {part: labels == label for part, label in obj.part_labels.items()}
        mask = np.logical_or.reduce(list(part_masks.values()))
        if mask.any():
            truths.append(ObjectTruth(obj.name, obj.class_name, obj.colour, mask, mask_box(mask), part_masks))
    return truths


@dataclass(frozen=True)
class CameraView:
    """One rendered frame of a scene and its ground truth."""

    rgb: np.ndarray
    labels: np.ndarray
    objects: list[ObjectTruth]
    X_WC: np.ndarray | None = None     # the camera pose of the frame


def camera_frame(scenario, station=None):
    """(rgb, depth m, labels, X_WC 4x4, station) of the scenario's wrist camera at the observation pose.
    `station`: the scenario's, built already (`build_station`; its default state is that pose), rendered from
    a context of its own: the same pictures as a station built for them, without building one (0.3 s)."""
    from handover_drake.images import depth_array
    from handover_drake.station import build_holding_diagram

    if station is None:
        diagram, station = build_holding_diagram(scenario)
    else:
        diagram = station.diagram
    context = diagram.CreateDefaultContext()
    return (rgb_array(diagram.GetOutputPort("camera.rgb_image").Eval(context)),
            depth_array(diagram.GetOutputPort("camera.depth_image").Eval(context)),
            label_array(diagram.GetOutputPort("camera.label_image").Eval(context)),
            diagram.GetOutputPort("camera.X_WC").Eval(context).GetAsMatrix4(), station)


def render_view(scenario, station=None) -> CameraView:
    """Render the scenario's wrist camera at the observation pose (`camera_frame`: on `station`, else one built
    for it)."""
    rgb, _, labels, X_WC, station = camera_frame(scenario, station)
    return CameraView(rgb, labels, objects_in_view(station, labels), X_WC)
