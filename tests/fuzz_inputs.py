"""The fuzz harness of issue 14: hostile scenario files, ``--set`` overrides, campaign files.

Run by ``tests/test_fuzz.py`` in a fresh process (``python tests/fuzz_inputs.py FOLDER``),
so that the process' peak memory (:func:`peak_rss_mb`) bounds the memory of every input it
read. Hypothesis
generates the inputs (deterministically: the same examples in every run); each must be
accepted or refused with a :class:`~quadmpc.errors.ConfigError` — any other exception is
a failure — and be read within :data:`DEADLINE_MS`. The last line printed is JSON: how
many inputs of each kind were tried and refused, the slowest, and the peak memory.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadmpc.cli import parse_overrides
from quadmpc.errors import ConfigError
from quadmpc.io.campaign import campaign_from_dict
from quadmpc.io.scenario import load_scenario, read_scenario, scenario_from_dict

DEADLINE_MS = 30_000
PRESETS = ("thesis-fig-3.9", "thesis-fig-3.6", "thesis-fig-4.13", "thesis-fig-4.3",
           "ladrc-robustness")  # fmt: skip
STATS: dict[str, Any] = {"max_seconds": 0.0}
FOLDER = Path(".")

#: Anything a file or an override can hold: numbers of any size, non-finite floats, text,
#: nested lists and mappings.
leaves = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=30)
    | st.sampled_from(["10 deg", "-5 deg/s", "1e9", "eso", "siso", "step", "x", ""])
)
values = st.recursive(
    leaves,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
#: Texts that have broken readers: alias bombs, deep nesting, tags, repeated keys, long numbers.
HOSTILE_YAML = [
    "a: &a [x, x, x, x, x, x, x, x, x]\n"
    + "".join(
        f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n"
        for p, c in zip("abcdefgh", "bcdefghi", strict=True)
    ),
    "a: " + "[" * 700 + "]" * 700,
    "a: !!python/object/apply:os.system ['true']",
    "a: !!binary /w==",
    "a: !!set {x: null}",
    "a: 1\na: 2",
    "a: 1" + "1" * 5000,
    "x: &x [*x]",
    "- a\n- b",
    "",
    "\x00\x01",
]


def _timed(kind: str, action) -> None:
    """Run ``action``; count it as ``kind`` and as refused if it raises ConfigError."""
    start = time.perf_counter()
    try:
        action()
        refused = False
    except ConfigError as exc:
        refused = True
        message = str(exc)
        assert message.strip() and "<root>" not in message and "QuadParams." not in message, message
        STATS["longest_message"] = max(STATS.get("longest_message", 0), len(message))
    elapsed = time.perf_counter() - start
    STATS["max_seconds"] = max(STATS["max_seconds"], elapsed)
    STATS[kind] = STATS.get(kind, 0) + 1
    STATS[f"{kind}_refused"] = STATS.get(f"{kind}_refused", 0) + refused


def _accepted_scenario(path: Path | str, overrides: dict[str, Any] | None = None) -> None:
    scenario = load_scenario(path, overrides)
    assert scenario_from_dict(scenario.to_dict()) == scenario  # it round-trips
    scenario.warnings()


def _paths(data: Any, prefix: str = "") -> list[str]:
    """Every dotted path of nested mappings (the fields an override can address)."""
    if not isinstance(data, dict):
        return [prefix] if prefix else []
    out = [prefix] if prefix else []
    for key, value in data.items():
        out += _paths(value, f"{prefix}.{key}" if prefix else str(key))
    return out


BASES = {name: read_scenario(name) for name in PRESETS}
PATHS = sorted({p for data in BASES.values() for p in _paths(data)} | {
    "vehicle.overrides.mass", "vehicle.overrides.drag", "plant.mismatch.kf",
    "controller.loops.x.N", "controller.loops.z.bounds.F", "params.t_end", "params.Ts",
})  # fmt: skip


@st.composite
def scenario_texts(draw) -> tuple[str, bytes]:
    """A preset with some fields replaced by anything, as YAML or JSON, maybe damaged."""
    data = json.loads(json.dumps(BASES[draw(st.sampled_from(PRESETS))]))
    for path in draw(st.lists(st.sampled_from(PATHS), min_size=0, max_size=3)):
        node = data
        *parents, last = path.split(".")
        for part in parents:
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[last] = draw(values)
    form = draw(st.sampled_from(["yaml", "json", "hostile", "damaged", "utf16"]))
    if form == "json":
        return ".yaml", json.dumps(data, default=str).encode()
    text = yaml.safe_dump(data, allow_unicode=True)
    if form == "hostile":
        text = draw(st.sampled_from(HOSTILE_YAML)).replace("a:", "description:", 1) + "\n" + text
    raw = text.encode("utf-16" if form == "utf16" else "utf-8")
    if form == "damaged":
        at = draw(st.integers(0, max(0, len(raw) - 1)))
        raw = raw[:at] + draw(st.binary(max_size=8)) + raw[at + draw(st.integers(0, 8)) :]
    return draw(st.sampled_from([".yaml", ".yaml", ".toml"])), raw


@settings(max_examples=520, deadline=DEADLINE_MS, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(scenario_texts())
def fuzz_scenario_files(case: tuple[str, bytes]) -> None:
    suffix, raw = case
    path = FOLDER / f"case{suffix}"
    path.write_bytes(raw)
    _timed("scenario_files", lambda: _accepted_scenario(path))


override_texts = st.one_of(
    st.text(max_size=40),
    values.map(lambda v: yaml.safe_dump(v, default_flow_style=True).strip()),
    st.sampled_from(HOSTILE_YAML),
)


@settings(max_examples=220, deadline=DEADLINE_MS, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(
    st.one_of(st.sampled_from(PATHS), st.text(alphabet="abcxyz.0_9", min_size=1, max_size=20)),
    override_texts,
    st.sampled_from(PRESETS),
)
def fuzz_overrides(path: str, text: str, preset: str) -> None:
    _timed("overrides", lambda: _accepted_scenario(preset, parse_overrides([f"{path}={text}"])))


@settings(max_examples=120, deadline=DEADLINE_MS, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))  # fmt: skip
@given(
    seeds=st.one_of(
        st.none(),
        st.lists(st.one_of(st.integers(-3, 10**7), st.booleans(), st.floats()), max_size=5),
        st.fixed_dictionaries({"start": st.integers(-2, 10), "count": st.integers(-1, 2_000_000)}),
        values,
    ),
    grid=st.dictionaries(
        st.sampled_from([*PATHS[:40], "duration", "seed"]),
        st.lists(values, min_size=0, max_size=3),
        max_size=2,
    ),
    variants=st.dictionaries(
        st.text(max_size=8), st.dictionaries(st.sampled_from(PATHS), values, max_size=2), max_size=3
    ),
    extra=st.dictionaries(
        st.sampled_from(["metrics", "duration", "set", "bogus", "save_runs"]), values, max_size=2
    ),
)
def fuzz_campaigns(seeds: Any, grid: Any, variants: Any, extra: Any) -> None:
    data = {"name": "fuzz", "scenario": "thesis-fig-3.9", "duration": 0.5, "seeds": seeds,
            "grid": grid, "variants": variants, **extra}  # fmt: skip

    def load() -> None:
        campaign = campaign_from_dict(data)
        if len(campaign) <= 50:
            ids = [run.id for run in campaign.iter_runs()]
            assert len(set(ids)) == len(ids) == len(campaign)

    _timed("campaigns", load)


def peak_rss_mb() -> float:
    """This process' peak resident memory (MB): Linux's VmHWM, which starts anew at exec
    (``ru_maxrss`` would count the parent's memory at the fork)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main(folder: str) -> None:
    global FOLDER
    FOLDER = Path(folder)
    STATS["baseline_rss_mb"] = peak_rss_mb()
    start = time.perf_counter()
    for fuzz in (fuzz_scenario_files, fuzz_overrides, fuzz_campaigns):
        fuzz()
    STATS["seconds"] = time.perf_counter() - start
    STATS["peak_rss_mb"] = peak_rss_mb()
    print(json.dumps(STATS))


if __name__ == "__main__":
    main(sys.argv[1])
