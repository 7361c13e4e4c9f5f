"""The per-solve log of a loop (:class:`quadmpc.control.loops.LoopLog`): what it keeps, in
what order, and how much memory it holds for it."""

from __future__ import annotations

import tracemalloc
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import quadmpc
from quadmpc.control.loops import LoopLog
from quadmpc.mpc.backends import SolveStatus
from quadmpc.simulation import result as result_module


@dataclass
class _Outcome:
    status: str
    fallback: str | None
    iterations: int
    slack_max: float


_STATUSES = [*SolveStatus, "tick"]  # a baseline's status is any text
_FALLBACKS = [None, "QP infeasible; applied the previous plan shifted one step", "non-finite x"]


class _SmallBlocks(LoopLog):
    _FIRST, _LARGEST = 2, 8  # many blocks in a few records


# one record: status, fallback, and whether the log is read after it
_records = st.lists(
    st.tuples(st.sampled_from(_STATUSES), st.sampled_from(_FALLBACKS), st.booleans()),
    max_size=120,
)


@settings(max_examples=150, deadline=None)
@given(records=_records, limit=st.sampled_from([None, 0, 1, 3, 7, 20, 50]))
def test_the_log_keeps_the_latest_records_in_order(records, limit):
    """Against a list of every record: whatever the blocks, the limit and the reads between
    records, the log gives the latest ``limit`` records, and an array it gave is never
    changed by later records."""
    log = _SmallBlocks(2, 1, limit)
    every: list[tuple] = []
    given_out: list[tuple[dict[str, np.ndarray], dict[str, np.ndarray]]] = []
    for k, (status, fallback, read) in enumerate(records):
        outcome = _Outcome(status, fallback, k % 5, 0.5 * k)
        log.record(0.1 * k, np.array([k, -k]), outcome, np.array([2.0 * k]), 1e-6 * k)
        every.append(
            (0.1 * k, [k, -k], [2.0 * k], str(status), fallback or "", 1e-6 * k, k % 5, 0.5 * k)
        )
        if read:
            arrays = log.arrays()
            given_out.append((arrays, {key: v.copy() for key, v in arrays.items()}))
    kept = every if limit is None else every[max(0, len(every) - limit) :] if limit else []
    got = log.arrays()
    assert log.total == len(records)
    assert got["t"].tolist() == [r[0] for r in kept]
    assert got["ref"].reshape(-1, 2).tolist() == [r[1] for r in kept]
    assert got["u"].reshape(-1, 1).tolist() == [r[2] for r in kept]
    assert got["status"].tolist() == [r[3] for r in kept]
    assert got["fallback"].tolist() == [r[4] for r in kept]
    assert got["solve_time"].tolist() == [r[5] for r in kept]
    assert got["iterations"].tolist() == [r[6] for r in kept]
    assert got["slack"].tolist() == [r[7] for r in kept]
    assert all(type(v) is str for v in got["status"])  # the text, not the enum member
    for arrays, copies in given_out:
        for key, value in arrays.items():
            np.testing.assert_array_equal(value, copies[key])


def test_clear_forgets_every_record_and_text():
    log = LoopLog(1, 1)
    for k in range(600):
        log.record(
            k, np.zeros(1), _Outcome("optimal", "x" if k % 2 else None, 1, 0.0), np.ones(1), 0
        )
    log.clear()
    log.record(1.0, np.zeros(1), _Outcome("tick", None, 0, 0.0), np.ones(1), 0.0)
    assert log.total == 1
    assert log.arrays()["status"].tolist() == ["tick"]
    assert log._texts == {"": 0, "tick": 1}


def test_a_long_log_holds_its_records_once():
    """200 000 single-input records: the log and the arrays read from it hold about 56 bytes
    per record at any moment (no capacity doubling, no block copied while it grows, never the
    blocks and their join whole at once), measured by tracemalloc."""
    n = 200_000
    outcome = _Outcome(SolveStatus.OPTIMAL, None, 0, 0.0)
    ref, u = np.zeros(1), np.zeros(1)
    tracemalloc.start()
    try:
        log = LoopLog(1, 1)
        for k in range(n):
            log.record(0.1 * k, ref, outcome, u, 1e-5)
        held = tracemalloc.get_traced_memory()[0]
        arrays = log.arrays()
        after, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    per_record = 6 * 8 + 2 * 4  # six 8-byte columns, two 4-byte text codes
    assert held < 1.15 * per_record * n
    # reading adds the texts (an 8-byte pointer each) and joins a column at a time
    assert after < 1.15 * (per_record + 16) * n
    assert peak < 1.15 * (per_record + 16 + 8) * n
    assert arrays["t"].size == n


def test_a_saved_solve_table_is_written_in_bounded_parts(monkeypatch):
    """The solve table's parts hold at most TABLE_PART_ROWS rows; together they are the table
    made in one part."""
    result = quadmpc.simulate_scenario(quadmpc.load_scenario("thesis-fig-4.13", {"duration": 2.0}))
    import pyarrow as pa

    whole = pa.concat_tables(list(result.table_parts()["loops"]))
    monkeypatch.setattr(result_module, "TABLE_PART_ROWS", 7)
    parts = list(result.table_parts()["loops"])
    assert max(p.num_rows for p in parts) == 7
    assert len(parts) == sum(-(-len(log["t"]) // 7) for log in result.loops.values())
    assert pa.concat_tables(parts).equals(whole)
    assert set(whole["loop"].to_pylist()) == set(result.loops)


def test_an_empty_solve_log_is_saved_with_its_columns():
    result = quadmpc.simulate_scenario(
        quadmpc.load_scenario("thesis-fig-4.13", {"duration": 1.0, "controller.log_limit": 0})
    )
    parts = list(result.table_parts()["loops"])
    assert len(parts) == len(result.loops) and all(p.num_rows == 0 for p in parts)
    assert {"loop", "status", "solve_time", "ref_x", "u_tau_y"} <= set(parts[0].column_names)


@pytest.mark.parametrize("limit", [None, 5])
def test_a_saved_run_reads_back_its_texts_as_a_flight_holds_them(tmp_path, limit):
    sc = quadmpc.load_scenario("thesis-fig-4.13", {"duration": 1.0, "controller.log_limit": limit})
    result = quadmpc.simulate_scenario(sc)
    quadmpc.io.save_result(result, tmp_path)
    back = quadmpc.io.load_result(tmp_path)
    for loop, log in result.loops.items():
        for key in ("status", "fallback"):
            assert back.loops[loop][key].dtype == object == log[key].dtype
            assert back.loops[loop][key].tolist() == log[key].tolist()


@pytest.mark.parametrize("limit", [1, 7, 20])
def test_a_bounded_log_holds_at_most_twice_its_limit_and_two_blocks(limit):
    log = _SmallBlocks(1, 1, limit)
    held, unread = [], []
    for k in range(500):
        log.record(k, np.zeros(1), _Outcome("optimal", None, 0, 0.0), np.zeros(1), 0.0)
        held.append(sum(block[0].size for block in log._full) + log._t.size)
        if k < 97:
            unread.append(held[-1])
        elif k % 97 == 0:
            log.arrays()  # joins the kept records into one block
    assert max(unread) <= limit + 2 * _SmallBlocks._LARGEST
    assert max(held) <= 2 * limit + 2 * _SmallBlocks._LARGEST
    assert log.arrays()["t"].tolist() == list(range(500 - limit, 500))
