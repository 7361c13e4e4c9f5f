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
#: Absolute tolerance on stored samples, relative and absolute tolerances on metrics:
#: round-off of another BLAS or CPU, far below any physical change. The absolute one on
#: metrics covers those that are zero but for round-off (an LADRC estimate's final error,
#: 1e-14 where the goldens were made, 2e-12 on an AMD EPYC).
ATOL, RTOL, ATOL_METRIC = 1e-6, 1e-6, 1e-9

#: Presets whose controller reconfigures on the loss its fault detector estimated: that
#: estimate comes from one tick of high-gain observer estimates, whose round-off differs
#: between CPUs and BLAS kernels, and it moves the rest of the flight by more. Measured
#: against the stored runs: samples within 2.8e-6 on an AMD EPYC (OpenBLAS's Zen
#: kernels) and 7.0e-6 with OpenBLAS's Sandybridge kernels (``OPENBLAS_CORETYPE``), both
#: from the detection on (1e-13 before it); metrics within 7.8e-5 relative, the largest
#: that of slack_max_theta (1.2e-4) by 9e-9. Their tolerances: (samples, metrics relative,
#: metrics absolute).
AFTER_DETECTION = {"motor-fault": (5e-5, 1e-4, 1e-7), "motor-fault-hover": (5e-5, 1e-4, 1e-7)}


def test_every_preset_has_a_golden_run():
    stored = {p.stem for p in GOLDEN.glob("*.npz")}
    assert stored == set(PRESETS), sorted(stored ^ set(PRESETS))
    assert set(AFTER_DETECTION) <= set(PRESETS), sorted(set(AFTER_DETECTION) - set(PRESETS))


@pytest.mark.slow
@pytest.mark.parametrize("name", PRESETS)
def test_preset_reproduces_its_golden_run(preset_results, name):
    result = preset_results[name]
    atol, rtol, atol_metric = AFTER_DETECTION.get(name, (ATOL, RTOL, ATOL_METRIC))
    with np.load(GOLDEN / f"{name}.npz") as stored:
        now = samples(result)
        assert set(now) == set(stored.files)
        for column in stored.files:
            np.testing.assert_allclose(
                now[column], stored[column], rtol=0, atol=atol, err_msg=f"{name}: {column}"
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
            assert got == pytest.approx(want, rel=rtol, abs=atol_metric), f"{name}: {key}"
        else:
            assert got == want, f"{name}: {key}"
