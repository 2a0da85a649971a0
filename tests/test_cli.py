"""The command line: scene JSON, rendered images, help, and errors."""

import json

import cv2
import numpy as np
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


def test_gaze_verb_tracks_a_face_video(tmp_path, capsys):
    from skimage import data
    face = cv2.cvtColor(cv2.resize(data.astronaut(), (320, 320)), cv2.COLOR_RGB2BGR)
    video = tmp_path / "face.mp4"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), 30, (320, 320))
    for k in range(12):
        writer.write(face if k < 8 else face * 0)      # the last frames have no face
    writer.release()
    scene = tmp_path / "scene.png"
    cv2.imwrite(str(scene), face)
    out = tmp_path / "out"
    assert main(["gaze", "--video", str(video), "--scene-image", str(scene), "--out", str(out)]) == 0
    track = json.loads((out / "gaze_track.json").read_text())
    assert len(track) == 12
    assert all(row["face_found"] for row in track[:8]) and not any(row["face_found"] for row in track[8:])
    assert track[-1]["u"] == track[7]["u"]          # no face: the estimate is held
    assert cv2.imread(str(out / "gaze_overlay.png")).shape == (480, 640, 3)
    assert (out / "gaze_track.csv").read_text().startswith("frame,time_s,face_found")


def test_gaze_verb_reports_a_missing_video(tmp_path, capsys):
    scene = tmp_path / "scene.png"
    cv2.imwrite(str(scene), np.zeros((48, 64, 3), np.uint8))
    assert main(["gaze", "--video", str(tmp_path / "nope.mp4"), "--scene-image", str(scene),
                 "--out", str(tmp_path)]) == 2
    assert "cannot open" in capsys.readouterr().err


def test_parse_prints_json_and_fails_without_an_object(capsys):
    assert main(["parse", "Grab", "the", "screwdriver's", "shaft."]) == 0
    assert json.loads(capsys.readouterr().out) == {"object": "screwdriver", "part": "shaft", "holder": "robot"}
    assert main(["parse", "hello there"]) == 1
    captured = capsys.readouterr()
    assert json.loads(captured.out) == {"object": None, "part": None, "holder": None}
    assert "no object" in captured.err


def test_evaluate_gives_each_protocol_its_own_trial_count_and_all_of_them_one_report(tmp_path, monkeypatch, capsys):
    import dataclasses

    from handover_drake.cli import evaluate
    seen = {}

    def recording(name):
        def run(args, scenario, out):
            seen[name] = args.trials
            out.mkdir(parents=True, exist_ok=True)
            (out / f"{name}.md").write_text(f"## {name}\n")
            return f"## {name}\n"
        return run

    monkeypatch.setattr(evaluate, "PROTOCOLS", {name: dataclasses.replace(p, run=recording(name))
                                                for name, p in evaluate.PROTOCOLS.items()})
    assert main(["evaluate", "--protocol", "stability", "--out", str(tmp_path), "--quiet"]) == 0
    assert seen == {"stability": 3}                              # Table 6: 3 trials per object and setting
    assert main(["evaluate", "--protocol", "all", "--out", str(tmp_path), "--quiet"]) == 0
    assert seen["gaze-margin"] == 10 and seen["stability"] == 3 and seen["e2e"] is None
    assert main(["evaluate", "--protocol", "stability", "--trials", "1", "--out", str(tmp_path), "--quiet"]) == 0
    assert seen["stability"] == 1
    report = (tmp_path / "report.md").read_text()
    assert report.index("## gaze\n") < report.index("## stability\n") < report.index("## e2e\n")


def test_bench_prints_one_target_and_its_figures_as_json(capsys):
    import json
    assert main(["bench", "language", "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].startswith("language bench") and "ms median" in lines[1]
    assert json.loads(lines[-1])["median_ms"] > 0
