"""Parameter sweeps: scenario overrides (a grid or a list) times protocols and seeds (`handover-drake sweep`).

A sweep file::

    scenario: my_scenario.yaml        # optional; the shipped one by default
    protocols: [stability]            # evaluate's protocol names
    seeds: [0, 20]                    # evaluate --seed values (default [0])
    options: {trials: 1, classes: "cup,banana"}   # more evaluate flags, for every run
    grid:                             # every combination ...
      gaze.sigma_px: [40, 57, 80]
      gripper.force_limit_n: [40, 60]
    # points: [{gaze.sigma_px: 40}, {gaze.sigma_px: 80, gaze.beta: 0.2}]   # ... or a list of points

`apply_overrides` sets dotted fields of the `Scenario` (a wrong name or type is an error naming it);
`headline` takes a protocol report's figures (its top-level numbers and its ``success`` rates).
"""

from __future__ import annotations

import dataclasses
import itertools
import re
from dataclasses import dataclass, field
from pathlib import Path

from handover_drake.scenario import Scenario, ScenarioError, load_scenario


@dataclass(frozen=True)
class SweepPlan:
    scenario: str | None
    protocols: tuple[str, ...]
    seeds: tuple[int, ...]
    points: tuple[dict, ...]
    options: dict = field(default_factory=dict)

    @property
    def settings(self) -> list[str]:
        """The swept settings, in the order they first appear."""
        return list(dict.fromkeys(key for point in self.points for key in point))


def apply_overrides(scenario: Scenario, overrides: dict) -> Scenario:
    """`scenario` with dotted fields replaced (``gaze.sigma_px: 40``), validated."""
    for path, value in overrides.items():
        names = str(path).split(".")
        scenario = _replace(scenario, names, value, str(path))
    return scenario.validate()


def _replace(node, names: list[str], value, path: str):
    if not dataclasses.is_dataclass(node) or names[0] not in {f.name for f in dataclasses.fields(node)}:
        known = ", ".join(f.name for f in dataclasses.fields(node)) if dataclasses.is_dataclass(node) else "none"
        raise ScenarioError(f"sweep: {path!r}: no setting {names[0]!r} here (known: {known})")
    current = getattr(node, names[0])
    if len(names) > 1:
        return dataclasses.replace(node, **{names[0]: _replace(current, names[1:], value, path)})
    if isinstance(current, bool) or not isinstance(current, (int, float, str, list)) or current is None:
        if not isinstance(value, type(current)) and current is not None:
            raise ScenarioError(f"sweep: {path!r} is a {type(current).__name__}, got {value!r}")
    elif isinstance(current, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    elif not isinstance(value, type(current)) or isinstance(value, bool) != isinstance(current, bool):
        raise ScenarioError(f"sweep: {path!r} is a {type(current).__name__}, got {value!r}")
    return dataclasses.replace(node, **{names[0]: value})


def load_sweep(path: str | Path, known_protocols) -> SweepPlan:
    import yaml

    path = Path(path)
    try:
        spec = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as error:
        raise ScenarioError(f"cannot read the sweep {path}: {error}") from None
    unknown = set(spec) - {"scenario", "protocols", "seeds", "options", "grid", "points"}
    if unknown:
        raise ScenarioError(f"{path}: unknown keys {sorted(unknown)} (scenario, protocols, seeds, options, grid, points)")
    protocols = tuple(spec.get("protocols") or ())
    bad = [p for p in protocols if p not in known_protocols]
    if not protocols or bad:
        raise ScenarioError(f"{path}: protocols must name some of {', '.join(known_protocols)}; got {list(protocols)}")
    if ("grid" in spec) == ("points" in spec):
        raise ScenarioError(f"{path}: give either a grid or a list of points")
    if "grid" in spec:
        grid = spec["grid"] or {}
        if not grid or not all(isinstance(v, list) and v for v in grid.values()):
            raise ScenarioError(f"{path}: each grid setting takes a non-empty list of values")
        points = tuple(dict(zip(grid, combo)) for combo in itertools.product(*grid.values()))
    else:
        points = tuple(dict(p) for p in spec["points"] or ())
        if not points or not all(isinstance(p, dict) for p in points):
            raise ScenarioError(f"{path}: points is a list of settings maps")
    scenario = spec.get("scenario")
    if scenario is not None:
        scenario = str((path.parent / scenario).resolve()) if not Path(scenario).is_absolute() else scenario
    base = load_scenario(scenario)
    for point in points:                              # every point is a valid scenario before anything runs
        apply_overrides(base, point)
    seeds = tuple(int(s) for s in (spec.get("seeds") or [0]))
    return SweepPlan(scenario, protocols, seeds, points, dict(spec.get("options") or {}))


def point_name(point: dict) -> str:
    """A folder name for a point: ``gaze.sigma_px=40_gripper.force_limit_n=60``."""
    text = "_".join(f"{key}={value}" for key, value in point.items())
    return re.sub(r"[^A-Za-z0-9_.=+-]", "-", text) or "base"


def headline(report: dict) -> dict[str, float]:
    """A protocol report's figures: its top-level numbers and its ``success`` rates (one level down)."""
    figures = {}
    for key, value in report.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            figures[key] = float(value)
        elif key == "success" and isinstance(value, dict):
            figures.update({f"success.{k}": float(v) for k, v in value.items()
                            if isinstance(v, (int, float)) and not isinstance(v, bool)})
    return figures
