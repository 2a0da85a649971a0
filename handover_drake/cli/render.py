"""`render`: the wrist camera's colour, depth and label images as PNGs."""

from __future__ import annotations

import json
from pathlib import Path

from handover_drake.cli.common import add_scenario_flags, scenario_of


def add(verbs) -> None:
    """The `render` verb's flags."""
    render = verbs.add_parser("render", help="save the wrist camera's images as PNGs",
                              description="Render the wrist camera from the observation pose and save rgb.png, "
                                          "depth_mm.png (16-bit millimetres), depth_preview.png, label.png "
                                          "(ground truth, one colour per object part) and camera.json "
                                          "(intrinsics, X_WC, label names).")
    add_scenario_flags(render)
    render.add_argument("--out", default="out/render", help="output folder (default out/render)")
    render.add_argument("--settle", type=float, default=0.0, help="simulate this long before rendering (s)")
    render.set_defaults(func=run)



def run(args) -> int:
    from pydrake.systems.analysis import Simulator

    from handover_drake.images import depth_array, label_array, label_colours, rgb_array, save_depth, save_rgb
    from handover_drake.station import build_holding_diagram

    scenario = scenario_of(args)
    diagram, station = build_holding_diagram(scenario)
    simulator = Simulator(diagram)
    simulator.AdvanceTo(args.settle)
    context = simulator.get_context()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rgb = rgb_array(diagram.GetOutputPort("camera.rgb_image").Eval(context))
    depth = depth_array(diagram.GetOutputPort("camera.depth_image").Eval(context))
    labels = label_array(diagram.GetOutputPort("camera.label_image").Eval(context))
    save_rgb(out / "rgb.png", rgb)
    save_depth(out / "depth_mm.png", out / "depth_preview.png", depth)
    save_rgb(out / "label.png", label_colours(labels))
    X_WC = diagram.GetOutputPort("camera.X_WC").Eval(context)
    meta = {"labels": {str(k): v for k, v in station.label_names.items()},
            "X_WC": X_WC.GetAsMatrix4().round(6).tolist(),
            "intrinsics": {"width": scenario.camera.width, "height": scenario.camera.height,
                           "fx": scenario.camera.fx, "fy": scenario.camera.fy,
                           "cx": (scenario.camera.width - 1) / 2, "cy": (scenario.camera.height - 1) / 2}}
    (out / "camera.json").write_text(json.dumps(meta, indent=2))
    print(f"wrote {out}/rgb.png, depth_mm.png (16-bit, mm), depth_preview.png, label.png, camera.json")
    return 0


