"""Scenario YAML: round trip, defaults, and clear errors for bad files."""

import pytest

from handover_drake.scenario import ScenarioError, dump_scenario, load_scenario


def test_yaml_round_trip_gives_an_equal_scenario(small_scenario):
    text = dump_scenario(small_scenario)
    assert load_scenario(text=text) == small_scenario


def test_empty_file_gives_the_defaults(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("")
    assert load_scenario(path).scene.count == 9


@pytest.mark.parametrize("text, words", [
    ("objects:\n  - {class_name: teapot, xy: [0, 0]}\n", ["teapot", "unknown object class"]),
    ("objects:\n  - {class_name: mug, xy: [0.4, 0]}\n", ["off the table"]),
    ("objects:\n  - {class_name: mug, colour: purple, xy: [0, 0]}\n", ["colour", "purple"]),
    ("objects:\n  - {class_name: mug, scale: 3.0, xy: [0, 0]}\n", ["scale", "size range"]),
    ("robot: {base_xyz: [0, 0]\n", ["malformed YAML"]),
    ("robot:\n  wheels: 4\n", ["wheels"]),
    ("gripper: {force_limit_n: -5}\n", ["force_limit_n"]),
    ("scene: {count: 0}\n", ["scene.count"]),
    ("camera: {fx: 0}\n", ["focal"]),
    ("plant: {time_step_s: 1.0}\n", ["time_step_s"]),
    ("- just\n- a list\n", ["mapping"]),
])
def test_a_bad_scenario_names_its_problem(text, words):
    with pytest.raises(ScenarioError) as error:
        load_scenario(text=text)
    for word in words:
        assert word in str(error.value)


def test_a_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ScenarioError, match="not found"):
        load_scenario(tmp_path / "nope.yaml")
