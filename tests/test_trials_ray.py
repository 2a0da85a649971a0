"""Trials on a local Ray (`evaluate --engine ray`): the same records as worker processes, a dead worker's
trial tried again, a failing one recorded with its traceback, an interrupted run resumed."""

import json
import os
from pathlib import Path

import pytest
from conftest import optional_missing

from handover_drake.cli import main
from handover_drake.evaluation.trials import RayEngine, engine, run_trials

try:
    import ray  # noqa: F401
except ImportError:
    optional_missing("Ray is an optional extra: pip install '.[cluster]' (scripts/setup.sh does)")


@pytest.fixture(scope="module")
def local_ray():
    runner = RayEngine(num_cpus=2)
    with runner:
        yield runner


def square(spec: dict) -> dict:
    return {"success": True, "value": spec["k"] ** 2}


def dies_once(spec: dict) -> dict:
    marker = Path(spec["marker"])
    if not marker.exists():
        marker.write_text("died")
        os._exit(1)                                # the worker process dies mid-trial
    return {"success": True, "value": spec["k"]}


def always_fails(spec: dict) -> dict:
    with Path(spec["marker"]).open("a") as marker:
        marker.write("tried\n")
    raise ValueError(f"trial {spec['k']} cannot run")


def test_trials_on_a_local_ray_come_back_in_order_and_are_written_as_they_finish(local_ray, tmp_path):
    specs = [{"k": k} for k in range(6)]
    with engine(local_ray):
        results = run_trials(specs, square, tmp_path / "t.jsonl", progress=False)
    assert [r["value"] for r in results] == [k * k for k in range(6)]
    lines = [json.loads(line) for line in (tmp_path / "t.jsonl").read_text().splitlines()]
    assert sorted(line["spec"]["k"] for line in lines) == list(range(6))


def test_a_trial_whose_worker_dies_is_tried_again_and_one_that_raises_twice_is_recorded_with_its_traceback(
        local_ray, tmp_path):
    with engine(local_ray):
        died = run_trials([{"k": 7, "marker": str(tmp_path / "died")}], dies_once, tmp_path / "a.jsonl",
                          progress=False)
        failed = run_trials([{"k": 3, "marker": str(tmp_path / "failed")}], always_fails, tmp_path / "b.jsonl",
                            progress=False)
    assert died == [{"success": True, "value": 7}]
    assert not failed[0]["success"] and "ValueError" in failed[0]["outcome"] and "cannot run" in failed[0]["outcome"]
    assert "always_fails" in failed[0]["traceback"]
    assert (tmp_path / "failed").read_text().count("tried") == 2      # once, and once more
    assert json.loads((tmp_path / "b.jsonl").read_text())["result"]["outcome"] == failed[0]["outcome"]


def test_an_interrupted_run_resumes_on_ray_with_only_the_trials_left(local_ray, tmp_path):
    log = tmp_path / "r.jsonl"
    log.write_text(json.dumps({"spec": {"k": 0}, "result": {"success": True, "value": -1}}) + "\n")
    with engine(local_ray):
        results = run_trials([{"k": k} for k in range(3)], square, log, progress=False)
    assert [r["value"] for r in results] == [-1, 1, 4]                 # the first from the earlier run
    assert len(log.read_text().splitlines()) == 3


def test_a_stability_evaluation_on_ray_gives_the_records_of_two_worker_processes(tmp_path, capsys):
    common = ["evaluate", "--protocol", "stability", "--trials", "1", "--classes", "cup,banana", "--quiet"]
    assert main([*common, "--workers", "2", "--out", str(tmp_path / "processes")]) == 0
    assert main([*common, "--workers", "2", "--engine", "ray", "--out", str(tmp_path / "ray")]) == 0

    def records(folder):
        lines = [json.loads(line) for line in (folder / "stability.trials.jsonl").read_text().splitlines()]
        return {json.dumps(line["spec"], sort_keys=True): line["result"] for line in lines}

    by_processes, by_ray = records(tmp_path / "processes"), records(tmp_path / "ray")
    assert by_processes.keys() == by_ray.keys() and len(by_ray) >= 2
    for key in by_ray:
        a, b = dict(by_processes[key]), dict(by_ray[key])
        for result in (a, b):                    # the wall clock's, which no two runs share
            for timing in ("wall_s", "planning_s", "stages_s"):
                result.pop(timing, None)
        assert a == b, key
    assert (tmp_path / "ray" / "stability.md").read_text() == (tmp_path / "processes" / "stability.md").read_text()


def test_the_gaze_and_selection_scenes_on_ray_give_the_report_of_one_process(tmp_path):
    for protocol in ("gaze", "selection"):
        common = ["evaluate", "--protocol", protocol, "--scenes", "2", "--quiet"]
        assert main([*common, "--out", str(tmp_path / protocol / "one")]) == 0
        assert main([*common, "--workers", "2", "--engine", "ray", "--out", str(tmp_path / protocol / "ray")]) == 0
        one, on_ray = (json.loads((tmp_path / protocol / name / f"{protocol}.json").read_text()) for name in ("one", "ray"))
        assert one == on_ray and one["errors"] == 0
        assert len((tmp_path / protocol / "ray" / f"{protocol}.trials.jsonl").read_text().splitlines()) == 2


def test_the_gaze_margin_on_ray_gives_the_report_of_one_process_a_trial_per_participant_and_size(tmp_path):
    common = ["evaluate", "--protocol", "gaze-margin", "--trials", "1", "--quiet"]
    assert main([*common, "--out", str(tmp_path / "one")]) == 0
    assert main([*common, "--workers", "2", "--engine", "ray", "--out", str(tmp_path / "ray")]) == 0
    one, on_ray = (json.loads((tmp_path / name / "gaze-margin.json").read_text()) for name in ("one", "ray"))
    assert one == on_ray and one["errors"] == 0
    lines = (tmp_path / "ray" / "gaze-margin.trials.jsonl").read_text().splitlines()
    assert len(lines) == len(one["settings"]["sizes_cm"]) * len(one["per_participant_cm"]["small"]) == 9
    assert (tmp_path / "ray" / "gaze-margin.md").read_text() == (tmp_path / "one" / "gaze-margin.md").read_text()
