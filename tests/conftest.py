"""Shared fixtures: small scenarios that build fast."""

import dataclasses
import time

import pytest

from handover_drake.scenario import ObjectPlacement, Scenario, load_scenario


@pytest.fixture(scope="session")
def default_scenario() -> Scenario:
    return load_scenario()


@pytest.fixture()
def small_scenario(default_scenario) -> Scenario:
    """Three objects at fixed places: quick to build and simulate."""
    objects = [ObjectPlacement("mug", "red", 1.0, [-0.1, 0.1], 30.0),
               ObjectPlacement("screwdriver", "yellow", 1.0, [0.1, -0.1], -45.0),
               ObjectPlacement("chef_can", "blue", 1.0, [0.1, 0.12], 0.0)]
    return dataclasses.replace(default_scenario, objects=objects).validate()


def optional_missing(reason: str) -> None:
    """An optional install (speech, gaze net, browser, Ray, jemalloc) is missing: skip, saying why; but fail where
    scripts/test.sh runs (CI sets HANDOVER_REQUIRE_OPTIONAL=1 after installing them all)."""
    import os

    if os.environ.get("HANDOVER_REQUIRE_OPTIONAL") == "1":
        pytest.fail(f"an optional install that scripts/setup.sh makes is missing: {reason}")
    pytest.skip(reason, allow_module_level=True)


def wait_for(condition, timeout_s=10.0, step=None):
    """`condition()` once it is true (`step()` between tries, or 20 ms), AssertionError after `timeout_s`."""
    end = time.perf_counter() + timeout_s
    while time.perf_counter() < end:
        if step is not None:
            step()
        value = condition()
        if value:
            return value
        if step is None:
            time.sleep(0.02)
    raise AssertionError(f"not within {timeout_s} s")
