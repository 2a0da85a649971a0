"""Build the station for a seeded scene, let it settle, and save what the wrist camera sees.

    python examples/01_station.py [SEED]

Shows the three things a newcomer needs first: a Scenario (YAML + overrides), the
station Diagram and its named ports, and a Simulator advancing it.
"""

import sys

from pydrake.systems.analysis import Simulator

from handover_drake.images import depth_array, rgb_array, save_rgb
from handover_drake.scenario import load_scenario, with_overrides
from handover_drake.station import build_holding_diagram

seed = int(sys.argv[1]) if len(sys.argv) > 1 else 0
scenario = with_overrides(load_scenario(), seed=seed)     # the shipped default.yaml, another scene
diagram, station = build_holding_diagram(scenario)        # station + joint hold + open gripper
for obj in station.objects:
    print(f"{obj.name:24s} {obj.colour:7s} parts: {', '.join(obj.part_labels)}")

simulator = Simulator(diagram)
simulator.AdvanceTo(1.0)                                  # objects settle, the arm holds its pose
context = simulator.get_context()
rgb = rgb_array(diagram.GetOutputPort("camera.rgb_image").Eval(context))
depth = depth_array(diagram.GetOutputPort("camera.depth_image").Eval(context))
print(f"camera at {diagram.GetOutputPort('camera.X_WC').Eval(context).translation().round(3)}, "
      f"table {depth[240, 320]:.3f} m below")
save_rgb("wrist_camera.png", rgb)
print("saved wrist_camera.png")
