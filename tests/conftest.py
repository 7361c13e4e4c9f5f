"""Shared fixtures: every preset, built and flown once per test session; the property
tests' profile."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

import quadmpc

# The property tests draw the same examples on every run, so that a red run means a change
# and not an unlucky draw; QUADMPC_HYPOTHESIS=explore draws new ones (and keeps failures in
# the local example database).
settings.register_profile("fixed", derandomize=True, database=None)
settings.register_profile("explore")
settings.load_profile("explore" if os.environ.get("QUADMPC_HYPOTHESIS") == "explore" else "fixed")


@pytest.fixture(scope="session")
def preset_scenarios() -> dict[str, object]:
    """Every preset scenario, by name."""
    return {s["name"]: quadmpc.load_scenario(s["name"]) for s in quadmpc.list_scenarios()}


@pytest.fixture(scope="session")
def preset_results(preset_scenarios) -> dict[str, object]:
    """Every preset run once: quadrotor flights and LADRC experiments."""
    return {name: quadmpc.simulate_scenario(sc) for name, sc in preset_scenarios.items()}


@pytest.fixture
def failing_saves(monkeypatch):
    """``fail(error, patch=monkeypatch)``: from then on (until ``patch`` is undone) every
    Parquet file written while saving a run leaves half a file and raises ``error`` (a full
    disk, an interruption). The series a flight streams to its file as it goes is written
    by the simulator and not affected."""
    import pandas as pd

    from quadmpc.io import files
    from quadmpc.simulation.series import SeriesWriter

    def fail(error: BaseException, patch: pytest.MonkeyPatch = monkeypatch) -> None:
        def half_written(self, path, *args, **kwargs):
            Path(path).write_bytes(b"PAR1 half")
            raise error

        class HalfWriter(SeriesWriter):
            def close(self) -> None:
                self.path.write_bytes(b"PAR1 half")
                raise error

        patch.setattr(pd.DataFrame, "to_parquet", half_written)
        patch.setattr(files, "SeriesWriter", HalfWriter)

    return fail
