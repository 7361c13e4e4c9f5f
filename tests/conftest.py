"""Shared fixtures: every preset, built and flown once per test session."""

from __future__ import annotations

import pytest

import quadmpc


@pytest.fixture(scope="session")
def preset_scenarios() -> dict[str, object]:
    """Every preset scenario, by name."""
    return {s["name"]: quadmpc.load_scenario(s["name"]) for s in quadmpc.list_scenarios()}


@pytest.fixture(scope="session")
def preset_results(preset_scenarios) -> dict[str, object]:
    """Every preset run once: quadrotor flights and LADRC experiments."""
    return {name: quadmpc.simulate_scenario(sc) for name, sc in preset_scenarios.items()}
