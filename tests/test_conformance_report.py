"""The conformance report (issue 15): the thesis presets are the thesis' formulation, the
companion presets switch one option on, the loop analysis is exact, verdicts follow the
runs, and the page regenerates byte for byte (on short flights)."""

from __future__ import annotations

import copy
import math
import re
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import quadmpc
from quadmpc import cli
from quadmpc.control import thesis_loops
from quadmpc.errors import ConfigError
from quadmpc.io import conformance as cf
from quadmpc.io.scenario import load_scenario, read_data_file, scenario_from_dict

DOCS = Path(__file__).resolve().parents[1] / "docs"
THESIS_FIGURES = (
    *("3.6", "3.7", "3.9", "3.10", "3.11", "3.12", "3.14", "3.15", "3.16"),
    *("4.3", "4.4", "4.6", "4.7", "4.11", "4.12", "4.13"),
)
MPC_PRESETS = [
    s.preset for s in cf.FIGURES if not s.preset.startswith(("thesis-fig-4.3", "thesis-fig-4.6"))
]
SCALE = 0.1  # the report's flights in the tests: a tenth of the presets' durations


# -- presets ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(set(MPC_PRESETS)))
def test_thesis_presets_are_the_thesis_formulation(name):
    """No preview, and loops that are the thesis' (Tables 3.1–3.3) without changes."""
    sc = load_scenario(name)
    assert sc.controller.preview is False
    loops = sc.controller.settings().loops
    assert dict(loops) == thesis_loops(sc.controller.architecture)
    assert "changed" not in cf.formulation(sc)


def test_cascade_outer_loop_bounds_only_what_table_3_1_bounds():
    outer = thesis_loops("cascade")["outer"]
    finite = {k for k, (lo, hi) in outer.bounds.items() if math.isfinite(lo) or math.isfinite(hi)}
    assert finite == {"x", "y", "z", "phi", "theta"}
    assert outer.bounds["vz"] == (-math.inf, math.inf)  # the ż command: explicitly free


def test_companions_are_their_thesis_preset_with_one_option_on():
    found = [
        (name, suffix, base)
        for base in {s.preset for s in cf.FIGURES}
        for name, suffix in cf.companions(base)
    ]
    assert {suffix for _, suffix, _ in found} == set(cf.COMPANIONS)
    for name, suffix, base in found:
        companion = load_scenario(name).to_dict()
        expected = load_scenario(base, dict(cf.COMPANIONS[suffix])).to_dict()
        for key in ("name", "description"):
            companion.pop(key), expected.pop(key)
        assert companion == expected, name
        assert load_scenario(name).to_dict() != load_scenario(base).to_dict()


def test_an_infinite_bound_frees_a_virtual_input_and_round_trips(tmp_path):
    data = read_data_file(
        Path(str(resources.files("quadmpc") / "scenarios" / "thesis-fig-3.6.yaml"))
    )
    data["controller"]["loops"] = {"outer": {"bounds": {"vz": [-math.inf, math.inf]}}}
    path = tmp_path / "free.yaml"
    path.write_text(yaml.safe_dump(data))
    assert "- -.inf" in path.read_text()
    sc = quadmpc.load_scenario(path)
    assert sc.controller.loops["outer"].bounds["vz"] == (-math.inf, math.inf)
    assert scenario_from_dict(yaml.safe_load(yaml.safe_dump(sc.to_dict()))) == sc
    for wrong in ([math.inf, math.inf], [-math.inf, -math.inf], [math.nan, 1.0]):
        with pytest.raises(ConfigError, match=r"controller\.loops\.outer\.bounds\.vz"):
            load_scenario("thesis-fig-3.6", {"controller.loops.outer.bounds.vz": wrong})
    with pytest.raises(ConfigError, match=r"\[-\.inf, \.inf\] leaves it free"):
        load_scenario("thesis-fig-3.6", {"controller.loops.outer.bounds.vz": None})


# -- loop analysis ---------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("preset", "loop"),
    [("thesis-fig-3.7", "inner"), ("thesis-fig-3.10", "psi"), ("thesis-fig-3.10", "x")],
)
def test_loop_law_is_the_mpc_closed_on_its_model(preset, loop):
    """The law read from the MPC, iterated, equals the MPC itself in closed loop on the
    loop's model, from a state off trim towards a moved (held) reference."""
    mpc_loop = load_scenario(preset).make_controller().loops[loop]
    law = cf.loop_law(mpc_loop)
    model, mpc = mpc_loop.model, mpc_loop.mpc
    rng = np.random.default_rng(4)
    x = model.x_trim + 1e-3 * rng.standard_normal(len(model.states))
    r = mpc.C @ model.x_trim + 1e-3 * rng.standard_normal(mpc.p)
    x_law = x.copy()
    for _ in range(50):
        x = model.Ad @ x + model.Bd @ mpc.solve(x, r, model.cd).u0 + model.cd
        x_law = law.A @ x_law + law.B @ r + _affine(law, mpc_loop)
    np.testing.assert_allclose(x_law, x, atol=1e-9)
    assert np.max(np.abs(x - model.x_trim)) > 1e-4  # the loop moved: a real comparison


def _affine(law: cf.LoopLaw, loop) -> np.ndarray:
    """The constant of the law's loop about the trim: it holds trim with the trim reference."""
    x0, r0 = loop.model.x_trim, loop.mpc.C @ loop.model.x_trim
    return x0 - law.A @ x0 - law.B @ r0


def test_loop_response_is_the_steady_state_of_a_sampled_sinusoid():
    mpc_loop = load_scenario("thesis-fig-3.10").make_controller().loops["psi"]
    law = cf.loop_law(mpc_loop)
    omega = 2 * math.pi / 20.0
    k = np.arange(4000)
    r = np.cos(omega * mpc_loop.settings.Ts * k)
    x = np.zeros(len(law.states))
    y = np.empty(k.size)
    for i in k:
        y[i] = (law.C @ x)[0]
        x = law.A @ x + law.B[:, 0] * r[i]
    tail = k >= 3000  # many envelope time constants in
    basis = np.exp(1j * omega * mpc_loop.settings.Ts * k[tail])
    fitted = 2 * np.mean(y[tail] * np.conj(basis))  # the output's phasor at ω
    np.testing.assert_allclose(fitted, law.response(omega, "psi"), rtol=2e-3)
    mode = law.mode(["psi", "r"])
    assert np.isclose(abs(mode.z), math.exp(-mode.zeta * mode.omega_n * law.Ts))


def test_reference_sinusoids_read_the_scenario_over_the_class_defaults():
    waves = cf.reference_sinusoids({"kind": "pseudo-sine", "period": [10, 20, 30, 40]})
    assert waves["x"][1] == pytest.approx(2 * math.pi / 10) and set(waves) == {"x", "y", "z", "psi"}
    circle = cf.reference_sinusoids(load_scenario("thesis-fig-4.13").reference)
    assert circle["x"] == circle["y"] == (1.5, pytest.approx(2 * math.pi / 20.0))
    assert cf.reference_sinusoids({"kind": "step"}) == {}


# -- verdicts follow the runs ----------------------------------------------------------------
class _FakeRuns:
    """Runs that return given results (a verdict must follow them)."""

    def __init__(self, results: dict[str, object]) -> None:
        self.results = results

    def get(self, preset: str, *variants: str) -> object:
        return self.results[" + ".join((preset, *variants))]

    def scenario(self, preset: str, *variants: str):
        return load_scenario(preset)


@pytest.fixture(scope="module")
def short_flight():
    return quadmpc.simulate_scenario(load_scenario("thesis-fig-3.9", {"duration": 1.5}))


def _with_metrics(result, **metrics):
    out = copy.copy(result)
    out.__dict__["metrics"] = {**result.metrics, **metrics}
    return out


@pytest.mark.parametrize(
    ("one", "two", "verdict"), [(8.0, 6.0, "matches"), (4.0, 5.0, "differs"), (3.0, 0.0, "differs")]
)
def test_overshoot_order_follows_the_measured_overshoots(short_flight, one, two, verdict):
    steps = {
        "thesis-fig-3.6": _with_metrics(short_flight, overshoot_pct_x=one, settling_time_x=5.0),
        "thesis-fig-3.9": _with_metrics(short_flight, overshoot_pct_x=two, settling_time_x=5.0),
    }
    ctx = cf.Context(_FakeRuns(steps))
    claim = cf.overshoot_order("a noticeable overshoot")(ctx, "thesis-fig-3.6")
    assert claim.verdict == verdict
    assert bool(claim.cause) == (verdict == "differs")
    assert cf.step_order(ctx).holds == (verdict == "matches")


@pytest.mark.parametrize(("settling", "verdict"), [(5.0, "matches"), (math.inf, "differs")])
def test_reaches_follows_the_settling_times(short_flight, settling, verdict):
    flight = _with_metrics(
        short_flight,
        **{f"settling_time_{ax}": settling for ax in "xyz"},
        **{f"overshoot_pct_{ax}": 1.0 for ax in "xyz"},
    )
    claim = cf.reaches("it reaches")(
        cf.Context(_FakeRuns({"thesis-fig-3.9": flight})), "thesis-fig-3.9"
    )
    assert claim.verdict == verdict


def test_constraints_verdict_follows_the_violations(short_flight):
    ctx = cf.Context(_FakeRuns({"thesis-fig-3.9": short_flight}))
    assert cf.constraints("respected")(ctx, "thesis-fig-3.9").verdict == "matches"
    lo, hi = short_flight.loop_info["theta"].bounds["theta"]
    over = _with_metrics(short_flight, violation_theta_theta=0.02 * (hi - lo))
    claim = cf.constraints("respected")(
        cf.Context(_FakeRuns({"thesis-fig-3.9": over})), "thesis-fig-3.9"
    )
    assert claim.verdict == "differs" and "theta.theta" in claim.cause


def test_wind_verdict_compares_the_flight_with_its_calm_twin(short_flight):
    calm = copy.copy(short_flight)
    moved = copy.copy(short_flight)
    moved.x = short_flight.x.copy()
    excursion = cf._excursion(short_flight.ref_pos)
    for shift, harmful_matches in ((0.0, False), (0.5 * excursion, True)):
        moved.x[:, 0] = short_flight.x[:, 0] + shift
        runs = _FakeRuns({"thesis-fig-3.9": moved, "thesis-fig-3.9 + calm": calm})
        ctx = cf.Context(runs)
        harmful = cf.wind("does not perform well", harmful=True)(ctx, "thesis-fig-3.9")
        resists = cf.wind("despite", harmful=False)(ctx, "thesis-fig-3.9")
        assert (harmful.verdict == "matches") == harmful_matches
        assert (resists.verdict == "matches") != harmful_matches
    assert cf.wind_deviation(moved, calm) == (pytest.approx(0.5 * excursion), pytest.approx(1.0))


def test_printed_numbers_compare_at_the_thesis_digits():
    assert cf._printed(0.36237, "0.3624") and not cf._printed(0.36251, "0.3624")
    assert cf._printed(36.0, "36") and not cf._printed(36.6, "36")


# -- the step ordering, measured on the full-length presets ----------------------------------
def test_thesis_step_ordering_holds_without_preview_and_not_with_it(preset_results):
    ctx = cf.Context(_FakeRuns({**preset_results}))
    assert cf.step_order(ctx).holds  # noticeable (scheme 1) against small (scheme 2)
    assert not cf.step_order(ctx, "-preview").holds


def test_run_prints_overshoot_and_settling(tmp_path):
    result = CliRunner().invoke(
        cli.app, ["run", "thesis-fig-3.9", "--no-plot", "--out", str(tmp_path / "r")]
    )
    assert result.exit_code == 0, result.output
    for metric in ("overshoot_pct_x", "settling_time_x"):
        assert metric in result.stdout


# -- the report ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def short_report() -> tuple[cf.Report, str]:
    report = cf.build_report(duration_scale=SCALE)
    return report, cf.render(report)


@pytest.mark.slow
def test_report_lists_every_figure_with_a_computed_verdict(short_report):
    report, text = short_report
    assert [f.spec.figure for f in report.figures] == list(THESIS_FIGURES)
    for f in report.figures:
        assert f"## Fig. {f.spec.figure} — " in text
        verdicts = {c.verdict for c in f.thesis.claims}
        expected = (
            "not stated in the thesis"
            if not verdicts
            else "differs"
            if "differs" in verdicts
            else "matches"
        )
        assert f.verdict == expected
        for claim in f.thesis.claims:
            assert claim.rule in cf.RULES
            assert claim.verdict == "matches" or claim.cause  # every difference has a cause
    stated = {f.spec.figure for f in report.figures if f.verdict != "not stated in the thesis"}
    assert stated == set(THESIS_FIGURES) - {"3.15", "4.7", "4.12"}
    assert f"--duration-scale {SCALE:g}" in text and "a test run" in text


@pytest.mark.slow
def test_report_regenerates_byte_for_byte(short_report, tmp_path):
    _, text = short_report
    out = tmp_path / "docs" / "conformance.md"
    result = CliRunner().invoke(
        cli.app, ["conformance", "--out", str(out), "--duration-scale", str(SCALE)]
    )
    assert result.exit_code == 0, result.output
    assert out.read_text(encoding="utf-8") == text
    assert re.search(r"Fig\. 3\.6\s+\S", result.stdout)


@pytest.mark.parametrize(
    ("args", "fragment"),
    [(["--duration-scale", "0"], "duration scale"), (["--out", "."], "is a folder")],
)
def test_conformance_refuses_bad_input_before_flying(args, fragment):
    result = CliRunner().invoke(cli.app, ["conformance", *args])
    assert result.exit_code == 2
    assert fragment in result.output and "flying" not in result.output


def test_committed_page_is_a_full_length_report_of_every_figure():
    text = (DOCS / "conformance.md").read_text(encoding="utf-8")
    assert "Generated by `quadmpc conformance`:" in text  # no --duration-scale: full length
    for figure in THESIS_FIGURES:
        assert f"## Fig. {figure} — " in text
    assert "docs/conformance.md" in (Path(__file__).resolve().parents[1] / "README.md").read_text()
