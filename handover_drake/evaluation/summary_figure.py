"""The picture a run leaves behind: the monitor view with the gaze heatmap, the candidate and
chosen boxes, the part region, the chosen grasp and the predicted hands, and the outcome."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def _draw_points(image: np.ndarray, pixels: np.ndarray, colour, radius: int = 2) -> None:
    for u, v in np.round(pixels).astype(int):
        if 0 <= u < image.shape[1] and 0 <= v < image.shape[0]:
            cv2.circle(image, (int(u), int(v)), radius, colour, -1, cv2.LINE_AA)


def summary_image(rgb: np.ndarray, heatmap: np.ndarray | None, selection, grasp, X_WC: np.ndarray, K,
                  caption: list[str]) -> np.ndarray:
    from handover_drake.evaluation.grasp_protocol import grasp_contacts, project
    from handover_drake.grasping.cograsp import gripper_points, hand_points

    image = rgb[:, :, :3].copy()
    if heatmap is not None and heatmap.shape == image.shape[:2] and heatmap.max() > 0:
        heat = cv2.applyColorMap((255 * heatmap / heatmap.max()).astype(np.uint8), cv2.COLORMAP_JET)[:, :, ::-1]
        weight = (0.55 * heatmap / heatmap.max())[:, :, None]
        image = (image * (1 - weight) + heat * weight).astype(np.uint8)
    if selection is not None:
        for candidate in selection.candidates:
            u0, v0, u1, v1 = candidate.box
            cv2.rectangle(image, (u0, v0), (u1 - 1, v1 - 1), (255, 255, 255), 1)
        if selection.object_box is not None:
            u0, v0, u1, v1 = selection.object_box
            cv2.rectangle(image, (u0, v0), (u1 - 1, v1 - 1), (40, 220, 40), 2)
        if selection.part_mask is not None and selection.part_mask.any():
            contours, _ = cv2.findContours(selection.part_mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                           cv2.CHAIN_APPROX_SIMPLE)
            cv2.drawContours(image, contours, -1, (0, 230, 230), 2)
    if grasp is not None and grasp.ok and grasp.grasp is not None:
        for hand in grasp.hands:
            _draw_points(image, project(hand_points(hand), X_WC, K), (255, 150, 40), 1)
        g = grasp.grasp
        _draw_points(image, project(gripper_points(g.X_WG, g.width_m), X_WC, K), (230, 40, 40), 1)
        contacts = project(grasp_contacts(g)[:2], X_WC, K)
        _draw_points(image, contacts, (255, 255, 0), 4)
        a, b = np.round(contacts).astype(int)
        cv2.line(image, tuple(int(x) for x in a), tuple(int(x) for x in b), (255, 255, 0), 1, cv2.LINE_AA)
    banner = np.full((22 * len(caption) + 8, image.shape[1], 3), 30, np.uint8)
    for k, line in enumerate(caption):
        cv2.putText(banner, line, (8, 20 + 22 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (235, 235, 235), 1, cv2.LINE_AA)
    return np.vstack([image, banner])


def save_summary(path: Path, handover, context, result) -> Path:
    """Write the summary picture of a finished `episode` run."""
    from handover_drake.images import save_rgb
    from handover_drake.settings import intrinsics

    selection = handover.selector.GetOutputPort("selection").Eval(handover.selector.GetMyContextFromRoot(context))
    grasp = handover.planner.GetOutputPort("grasp").Eval(handover.planner.GetMyContextFromRoot(context))
    heatmap = handover.heatmap.GetOutputPort("heatmap").Eval(handover.heatmap.GetMyContextFromRoot(context))
    stages = result.stages_s
    said = handover.parser.GetOutputPort("command").Eval(handover.parser.GetMyContextFromRoot(context)).text
    caption = [f'"{said}"',
               f"selected: {selection.object_label} (part {selection.part}, holder {selection.holder})   "
               f"grasp: {grasp.setting or '-'}",
               f"{result.outcome}   selection {stages.get('selection_s', 0):.2f} s, grasp "
               f"{stages.get('grasp_prediction_s', 0):.2f} s, pick {stages.get('pick_s', 0):.1f} s, "
               f"handover {stages.get('handover_s', 0):.1f} s (sim)"]
    image = summary_image(handover.view.rgb, heatmap, selection, grasp, handover.view.X_WC,
                          intrinsics(handover.station.scenario), caption)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_rgb(path, image)
    return path
