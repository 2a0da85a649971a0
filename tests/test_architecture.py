"""docs/ARCHITECTURE.md's wiring table is the handover Diagram as built, connection for connection."""

import re
from pathlib import Path

from handover_drake.diagram import build_handover_diagram

DOC = Path(__file__).resolve().parents[1] / "docs" / "ARCHITECTURE.md"
ROW = re.compile(r"^\| `([^`]+)` \| `([^`]+)` \| `([^`]+)` \| `([^`]+)` \|$")


def documented_connections() -> set[tuple[str, str, str, str]]:
    text = DOC.read_text()
    section = text.split("## The handover Diagram", 1)[1].split("\n## ", 1)[0]
    return {ROW.match(line).groups() for line in section.splitlines() if ROW.match(line)}


def test_the_architecture_documents_every_connection_of_the_handover_diagram(default_scenario):
    diagram = build_handover_diagram(default_scenario).diagram
    built = {(source.get_name(), source.get_output_port(o).get_name(), sink.get_name(), sink.get_input_port(i).get_name())
             for (sink, i), (source, o) in diagram.connection_map().items()}
    documented = documented_connections()
    assert len(documented) >= 30
    assert built - documented == set(), "wired but not in docs/ARCHITECTURE.md"
    assert documented - built == set(), "in docs/ARCHITECTURE.md but not wired"
    exported = [diagram.get_output_port(k).get_name() for k in range(diagram.num_output_ports())]
    assert "Exported outputs: " + ", ".join(f"`{name}`" for name in exported) + "." in DOC.read_text()
