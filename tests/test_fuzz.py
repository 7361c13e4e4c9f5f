"""Fuzzing (issue 14): hostile scenario files, overrides and campaign files, in a fresh process.

``tests/fuzz_inputs.py`` generates the inputs with Hypothesis; here it runs in a process of
its own so that its peak memory (VmHWM) bounds the memory of every input it read.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

HARNESS = Path(__file__).with_name("fuzz_inputs.py")


def test_hostile_inputs_are_refused_quickly_in_bounded_memory(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(HARNESS), str(tmp_path)],
        env={**os.environ, "MPLBACKEND": "Agg"},
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    stats = json.loads(proc.stdout.splitlines()[-1])
    assert stats["scenario_files"] >= 500 and stats["overrides"] >= 200
    assert stats["campaigns"] >= 100
    assert stats["scenario_files_refused"] > 0 and stats["overrides_refused"] > 0
    assert stats["max_seconds"] < 30
    assert stats["peak_rss_mb"] < 500, stats
