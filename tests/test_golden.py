"""Golden-run regressions: every preset reproduces its stored trajectory and metrics.

A failure here means a change moved a reproduced thesis figure (or another preset). If
that was intended, regenerate on purpose — ``python tests/golden/regenerate.py <preset>`` —
and say why in the commit.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import quadmpc

GOLDEN = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN))
from regenerate import samples, stable_metrics  # noqa: E402

PRESETS = [s["name"] for s in quadmpc.list_scenarios()]
#: Absolute tolerance on stored samples and relative tolerance on metrics: round-off of
#: another BLAS or CPU, far below any physical change.
ATOL, RTOL = 1e-6, 1e-6


def test_every_preset_has_a_golden_run():
    stored = {p.stem for p in GOLDEN.glob("*.npz")}
    assert stored == set(PRESETS), sorted(stored ^ set(PRESETS))


@pytest.mark.slow
@pytest.mark.parametrize("name", PRESETS)
def test_preset_reproduces_its_golden_run(preset_results, name):
    result = preset_results[name]
    with np.load(GOLDEN / f"{name}.npz") as stored:
        now = samples(result)
        assert set(now) == set(stored.files)
        for column in stored.files:
            np.testing.assert_allclose(
                now[column], stored[column], rtol=0, atol=ATOL, err_msg=f"{name}: {column}"
            )
    expected = json.loads((GOLDEN / f"{name}.json").read_text())
    metrics = stable_metrics(result.metrics)
    assert set(metrics) == set(expected)
    for key, want in expected.items():
        got = metrics[key]
        if isinstance(want, str) and want in ("inf", "-inf", "nan"):
            want = float(want)
        if isinstance(want, float) and math.isnan(want):
            assert math.isnan(got), key
        elif isinstance(want, (int, float)) and not isinstance(want, bool):
            assert got == pytest.approx(want, rel=RTOL, abs=1e-12), f"{name}: {key}"
        else:
            assert got == want, f"{name}: {key}"
