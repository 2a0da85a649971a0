"""docs/ARCHITECTURE.md's wiring table is the handover Diagram as built, connection for connection."""

import re
from pathlib import Path

from handover_drake.diagram import build_handover_diagram

DOC = Path(__file__).resolve().parents[1] / "docs" / "ARCHITECTURE.md"
ROW = re.compile(r"^\| `([^`]+)` \| `([^`]+)` \| `([^`]+)` \| `([^`]+)` \|$")


def documented_connections(heading: str = "## The handover Diagram") -> set[tuple[str, str, str, str]]:
    text = DOC.read_text()
    section = text.split(heading, 1)[1].split("\n## ", 1)[0]
    return {ROW.match(line).groups() for line in section.splitlines() if ROW.match(line)}


OBJECT_STATE = re.compile(r"^obj\d+_\w+\.state$")
STACKED = re.compile(r"^u\d+$")


def connections(diagram) -> set[tuple[str, str, str, str]]:
    """Each connection as (system, output, system, input); an object's state port is `<object>.state` and a
    stack's k-th input `u<k>`, as the table writes them."""
    def output(name):
        return "<object>.state" if OBJECT_STATE.match(name) else name

    def input_(name):
        return "u<k>" if STACKED.match(name) else name
    return {(source.get_name(), output(source.get_output_port(o).get_name()), sink.get_name(),
             input_(sink.get_input_port(i).get_name())) for (sink, i), (source, o) in diagram.connection_map().items()}


def test_the_architecture_documents_every_connection_of_the_handover_diagram(default_scenario):
    diagram = build_handover_diagram(default_scenario).diagram
    built = connections(diagram)
    documented = documented_connections()
    assert len(documented) >= 30
    assert built - documented == set(), "wired but not in docs/ARCHITECTURE.md"
    assert documented - built == set(), "in docs/ARCHITECTURE.md but not wired"
    exported = [diagram.get_output_port(k).get_name() for k in range(diagram.num_output_ports())]
    assert "Exported outputs: " + ", ".join(f"`{name}`" for name in exported) + "." in DOC.read_text()


def test_the_live_front_end_is_documented_as_the_rows_it_changes(default_scenario):
    import numpy as np

    from handover_drake.live import make_live_person

    person = make_live_person(default_scenario, frames=[np.zeros((48, 64, 3), np.uint8)], command="hand me the mug")
    try:
        built = connections(build_handover_diagram(default_scenario, person=person).diagram)
    finally:
        person.gaze.close()
    live_rows = documented_connections("## The live person's front end")
    gone = {("station", "<object>.state", "simulated_hand", "object_states")}
    expected = {row for row in documented_connections() if "simulated_user" not in (row[0], row[2])} - gone | live_rows
    assert len(live_rows) == 9
    assert built - expected == set(), "wired but not in docs/ARCHITECTURE.md"
    assert expected - built == set(), "in docs/ARCHITECTURE.md but not wired"


PACKAGE = Path(__file__).resolve().parents[1] / "handover_drake"
IMPORT = re.compile(r"^\s*(?:from|import)\s+(handover_drake(?:\.\w+)*)", re.MULTILINE)


def imports_of(path: Path) -> set[str]:
    return set(IMPORT.findall(path.read_text()))


def test_only_the_cli_and_the_evaluation_itself_import_the_evaluation():
    importers = {str(path.relative_to(PACKAGE)) for path in PACKAGE.rglob("*.py")
                 if any(name.startswith("handover_drake.evaluation") for name in imports_of(path))}
    outside = {name for name in importers if not name.startswith(("evaluation/", "cli/"))}
    assert outside == set()
    assert "cli/evaluate.py" in importers and len(importers) > 5   # the rule looks at real imports


def test_the_robot_side_never_imports_the_simulated_person():
    robot = [path for folder in ("perception", "grasping", "rmp", "systems") for path in (PACKAGE / folder).rglob("*.py")]
    robot += [PACKAGE / name for name in ("supervision.py", "settings.py", "station.py", "messages.py", "episode.py")]
    person_users = {str(path.relative_to(PACKAGE)) for path in robot
                    if any(name.startswith("handover_drake.person") for name in imports_of(path))}
    # The simulated person's LeafSystems are the person's front end, shells over person/.
    assert person_users <= {"systems/simulated_user.py", "systems/simulated_hand.py", "systems/person_visualizer.py"}


def test_another_person_front_end_plugs_into_the_robot_side_and_is_heard(default_scenario):
    # The robot's side is built once, whoever the person is: here a "person" who only types a command and
    # stares at one point (constant sources), no simulated user, no hand. The robot hears the command, and
    # the heatmap turns the fixed gaze into a pixel on the monitor.
    import dataclasses

    import numpy as np
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from handover_drake.diagram import add_robot_side
    from handover_drake.scenario import ObjectPlacement
    from handover_drake.station import build_station
    from handover_drake.systems.ports import constant_source

    scenario = dataclasses.replace(default_scenario, objects=[ObjectPlacement("mug", xy=[0.0, 0.0])]).validate()
    builder = DiagramBuilder()
    station = build_station(scenario)
    builder.AddNamedSystem("station", station.diagram)
    robot = add_robot_side(builder, station, scenario)
    head = np.asarray(scenario.user.head_position, float)
    m = scenario.monitor
    monitor_centre = np.asarray(m.bottom_left, float) + 0.5 * (np.asarray(m.width_vector, float)
                                                               + np.asarray(m.height_vector, float))
    direction = (monitor_centre - head) / np.linalg.norm(monitor_centre - head)
    for port, value in (("gaze_direction", direction), ("head_position", head)):
        builder.Connect(builder.AddSystem(ConstantVectorSource(value)).get_output_port(),
                        robot.heatmap.GetInputPort(port))
    typed = builder.AddSystem(constant_source("hand me the mug", "typed_command"))
    builder.Connect(typed.get_output_port(), robot.parser.GetInputPort("utterance"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.5)
    context = simulator.get_context()
    command = robot.parser.GetOutputPort("command").Eval(robot.parser.GetMyContextFromRoot(context))
    assert command.object == "mug"
    pixel = robot.heatmap.GetOutputPort("pixel_of_interest").Eval(robot.heatmap.GetMyContextFromRoot(context))
    assert np.allclose(pixel, [scenario.camera.width / 2, scenario.camera.height / 2], atol=2.0)


def module_imports() -> dict[str, set[str]]:
    """Each module of the package and the package modules it imports, function-local imports included."""
    import ast
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("handover_drake"):
                found |= {node.module} | {f"{node.module}.{alias.name}" for alias in node.names}
            elif isinstance(node, ast.Import):
                found |= {alias.name for alias in node.names if alias.name.startswith("handover_drake")}
        modules[name] = found
    return {name: {m for m in found if m in modules and m != name} for name, found in modules.items()}


def test_no_module_imports_itself_round_a_cycle():
    graph = module_imports()
    assert len(graph) > 60 and graph["handover_drake.diagram"]          # the graph is the real one
    done, on_path, cycles = set(), [], []

    def visit(module):
        on_path.append(module)
        for other in sorted(graph[module]):
            if other in on_path:
                cycles.append(on_path[on_path.index(other):] + [other])
            elif other not in done:
                visit(other)
        on_path.pop()
        done.add(module)

    for module in sorted(graph):
        if module not in done:
            visit(module)
    assert cycles == []
