"""The picture a run leaves behind: the monitor view with the gaze heatmap, the candidate and
chosen boxes, the part region, the chosen grasp and the predicted hands, and the outcome."""

from __future__ import annotations

from pathlib import Path

from handover_drake.images import summary_image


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
