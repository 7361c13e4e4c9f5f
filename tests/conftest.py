"""Shared fixtures: every preset, built and flown once per test session."""

from __future__ import annotations

import pytest

import quadmpc


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "slow: takes more than a few seconds (deselect with -m 'not slow')"
    )


@pytest.fixture(scope="session")
def preset_scenarios() -> dict[str, object]:
    """Every preset scenario, by name."""
    return {s["name"]: quadmpc.load_scenario(s["name"]) for s in quadmpc.list_scenarios()}


@pytest.fixture(scope="session")
def preset_results(preset_scenarios) -> dict[str, object]:
    """Every preset run once: quadrotor flights and LADRC experiments."""
    return {name: quadmpc.simulate_scenario(sc) for name, sc in preset_scenarios.items()}
