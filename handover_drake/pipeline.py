"""The robot's path from one RGB-D frame to a grasp, pure: Algorithm 1 then Algorithm 2.

`select_and_plan` is what the evaluation protocols, the benchmarks and the tests call; inside the
Diagram the same two steps are the `ObjectSelector` and the `GraspPlanner`, the selector's
segmentation travelling to the planner on a port (the table plane is fitted once per look).
"""

from __future__ import annotations

import numpy as np

from handover_drake.grasping.planner import PlannerConfig, plan_grasp
from handover_drake.messages import GraspResult, ParsedCommand, Selection
from handover_drake.perception.segmentation import Segmentation
from handover_drake.perception.selection import select_object


def select_and_plan(segmentation: Segmentation, heatmap: np.ndarray | None, command: ParsedCommand, detector,
                    config: PlannerConfig, descriptions=None) -> tuple[Selection, GraspResult]:
    """The object the gaze `heatmap` and the `command` pick out of the segmented frame (`select_object`,
    with the `detector`; `descriptions`: its output on this frame, when already computed), and the grasp
    planned for it on the same frame."""
    selection = select_object(segmentation, heatmap, command, detector, descriptions)
    return selection, plan_grasp(selection, segmentation, config)
