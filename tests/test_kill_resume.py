"""Campaigns killed and resumed (issue 14): SIGTERM and SIGKILL to the campaign process only.

Every run ends up recorded exactly once (a record, once written, is never written again),
and no process of the campaign — fork server, workers, resource tracker — is alive 5 s
after the campaign process died. The default run makes :data:`CYCLES` cycles;
``QUADMPC_KILL_CYCLES=20`` makes the twenty of the issue's acceptance.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest
import yaml

from quadmpc.io.campaign import load_campaign

CYCLES = int(os.environ.get("QUADMPC_KILL_CYCLES", "4"))
CAMPAIGN = {
    "name": "killed",
    "scenario": "thesis-fig-3.9",
    "duration": 1.0,
    "seeds": {"count": 8 * CYCLES},
}
ENV = {**os.environ, "MPLBACKEND": "Agg"}


def _session(sid: int) -> list[psutil.Process]:
    """The live processes of session ``sid`` (the campaign and everything it started)."""
    found = []
    for proc in psutil.process_iter():
        try:
            if os.getsid(proc.pid) == sid and proc.status() != psutil.STATUS_ZOMBIE:
                found.append(proc)
        except (psutil.Error, ProcessLookupError):
            continue
    return found


def _records(folder: Path) -> dict[str, int]:
    results = folder / "results"
    return (
        {p.name: p.stat().st_mtime_ns for p in results.glob("*.json")} if results.is_dir() else {}
    )


def _start(cwd: Path, log: Path) -> subprocess.Popen:
    args = [sys.executable, "-m", "quadmpc", "campaign", "c.yaml", "--out", "out", "--workers", "2"]
    with open(log, "w") as err:
        return subprocess.Popen(
            args, cwd=cwd, env=ENV, stdout=subprocess.DEVNULL, stderr=err, start_new_session=True
        )


@pytest.mark.slow
def test_kill_and_resume_every_run_exactly_once_and_no_process_left(tmp_path):
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(CAMPAIGN))
    out = tmp_path / "out"
    rng = random.Random(14)
    seen: dict[str, int] = {}
    worst = 0.0
    total = len(load_campaign(tmp_path / "c.yaml").runs())
    kills = 0
    for cycle in range(CYCLES):
        sig = signal.SIGTERM if cycle % 2 == 0 else signal.SIGKILL
        log = tmp_path / f"cycle{cycle}.err"
        proc = _start(tmp_path, log)
        before = len(_records(out))
        deadline = time.monotonic() + 120
        while len(_records(out)) == before and proc.poll() is None:
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        time.sleep(rng.uniform(0.0, 1.0))
        if proc.poll() is not None:
            break  # finished before the signal
        helpers = [p.pid for p in _session(proc.pid) if p.pid != proc.pid]
        if proc.poll() is not None:
            break  # finished while the helpers were listed
        assert helpers, "the campaign had started its workers"
        os.kill(proc.pid, sig)  # the campaign process only
        code = proc.wait(timeout=60)
        died = time.monotonic()
        if code == 0:  # it finished between the check above and the signal (or tore down)
            assert len(_records(out)) == total, log.read_text()
            break
        kills += 1
        assert code == (143 if sig == signal.SIGTERM else -signal.SIGKILL), log.read_text()
        while _session(proc.pid):
            assert time.monotonic() - died < 5, [p.cmdline() for p in _session(proc.pid)]
            time.sleep(0.05)
        worst = max(worst, time.monotonic() - died)
        text = log.read_text()
        assert "Traceback" not in text, text
        records = _records(out)
        assert {name: records[name] for name in seen} == seen  # nothing recorded twice
        seen = records
    assert kills >= 1, "no cycle was killed mid-campaign"
    final = subprocess.run(
        [sys.executable, "-m", "quadmpc", "campaign", "c.yaml", "--out", "out", "--workers", "2"],
        cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert final.returncode == 0, final.stderr
    runs = load_campaign(tmp_path / "c.yaml").runs()
    records = _records(out)
    assert sorted(records) == sorted(f"{run.id}.json" for run in runs)
    assert {name: records[name] for name in seen} == seen
    table = pd.read_parquet(out / "results.parquet")
    assert sorted(table["id"]) == sorted(run.id for run in runs) and table["id"].is_unique
    assert not [p for p in tmp_path.rglob("*") if p.name.endswith(".tmp")]
    print(f"{CYCLES} cycles; helpers gone at most {worst:.2f} s after the campaign process")
