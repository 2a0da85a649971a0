"""The command line: scene JSON, rendered images, help, and errors."""

import json

import cv2
import pytest

from handover_drake.cli import main


def test_scene_prints_the_seeded_objects_as_json(capsys):
    assert main(["scene", "--seed", "4"]) == 0
    scene = json.loads(capsys.readouterr().out)
    assert scene["seed"] == 4 and len(scene["objects"]) == 9
    first = scene["objects"][0]
    assert {"class", "colour", "parts", "xyz", "rpy_deg", "scale"} <= set(first)
    assert main(["scene", "--seed", "4"]) == 0
    assert json.loads(capsys.readouterr().out) == scene


def test_render_writes_colour_depth_and_label_pngs(tmp_path, capsys):
    assert main(["render", "--seed", "1", "--count", "8", "--out", str(tmp_path)]) == 0
    rgb = cv2.imread(str(tmp_path / "rgb.png"))
    depth = cv2.imread(str(tmp_path / "depth_mm.png"), cv2.IMREAD_UNCHANGED)
    assert rgb.shape == (480, 640, 3) and depth.dtype.name == "uint16"
    assert 600 < depth[240, 320] < 800            # mm to the table from the observation pose
    meta = json.loads((tmp_path / "camera.json").read_text())
    assert meta["intrinsics"]["fx"] == 615.0 and len(meta["labels"]) >= 8 * 2


def test_bad_scenario_exits_with_a_reason(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects:\n  - {class_name: teapot, xy: [0, 0]}\n")
    assert main(["scene", "--scenario", str(bad)]) == 2
    assert "teapot" in capsys.readouterr().err


def test_help_explains_each_verb(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    for verb in ("simulate", "render", "scene", "bench"):
        assert verb in out
