"""Shared fixtures: small scenarios that build fast."""

import dataclasses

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
