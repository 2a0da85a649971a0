"""`sweep`: scenario overrides x protocols x seeds, a folder per point, the table and plots; bad files named."""

import csv

import pytest

from handover_drake.cli import main
from handover_drake.cli.evaluate import PROTOCOLS
from handover_drake.evaluation.sweep import (
    apply_overrides,
    headline,
    load_sweep,
    point_name,
)
from handover_drake.scenario import ScenarioError


def test_a_two_point_sweep_runs_each_point_and_writes_its_table_and_plots(tmp_path, capsys):
    spec = tmp_path / "sweep.yaml"
    spec.write_text("protocols: [stability]\noptions: {trials: 1, classes: cup}\n"
                    "grid:\n  gripper.force_limit_n: [40, 60]\n")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    for force in (40, 60):
        folder = out / f"gripper.force_limit_n={force}"
        assert f"force_limit_n: {force}" in (folder / "scenario.yaml").read_text()
        assert (folder / "seed0" / "stability.trials.jsonl").read_text().count("\n") == 1
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    success = [r for r in rows if r["figure"] == "success.no_part"]
    assert [r["gripper.force_limit_n"] for r in success] == ["40", "60"]
    assert all(0.0 <= float(r["value"]) <= 1.0 for r in success)
    table = (out / "sweep.md").read_text()
    assert "| gripper.force_limit_n | seed | stability: success.no_part" in table and table.count("\n| 40 |") == 1
    assert (out / "sweep_stability__success_no_part.png").stat().st_size > 5_000
    assert "[2/2]" in capsys.readouterr().out


def test_overrides_set_nested_settings_and_a_wrong_name_or_type_is_named(default_scenario, tmp_path):
    changed = apply_overrides(default_scenario, {"gaze.sigma_px": 40, "gripper.force_limit_n": 45.5})
    assert changed.gaze.sigma_px == 40.0 and isinstance(changed.gaze.sigma_px, float)
    assert changed.gripper.force_limit_n == 45.5 and default_scenario.gaze.sigma_px == 57.0
    with pytest.raises(ScenarioError, match="no setting 'sigma'"):
        apply_overrides(default_scenario, {"gaze.sigma": 40})
    with pytest.raises(ScenarioError, match="'gaze.sigma_px' is a float"):
        apply_overrides(default_scenario, {"gaze.sigma_px": "wide"})
    bad = tmp_path / "bad.yaml"
    bad.write_text("protocols: [stability]\ngrid:\n  gaze.nope: [1, 2]\n")
    with pytest.raises(ScenarioError, match="no setting 'nope'"):
        load_sweep(bad, list(PROTOCOLS))
    bad.write_text("protocols: [tables]\npoints: [{gaze.beta: 0.2}]\n")
    with pytest.raises(ScenarioError, match="protocols must name some of"):
        load_sweep(bad, list(PROTOCOLS))
    assert main(["sweep", str(bad)]) == 2
    plan_file = tmp_path / "list.yaml"
    plan_file.write_text("protocols: [e2e]\nseeds: [0, 20]\npoints: [{gaze.beta: 0.2}, {gaze.beta: 0.3, gaze.alpha: 0.5}]\n")
    plan = load_sweep(plan_file, list(PROTOCOLS))
    assert plan.seeds == (0, 20) and plan.settings == ["gaze.beta", "gaze.alpha"] and len(plan.points) == 2
    assert point_name(plan.points[1]) == "gaze.beta=0.3_gaze.alpha=0.5"
    assert headline({"success": {"no_part": 0.9, "part": 1.0}, "trials": 69, "paper": {"x": 1}, "ok": True}) == \
        {"success.no_part": 0.9, "success.part": 1.0, "trials": 69.0}
