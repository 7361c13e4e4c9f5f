"""Linearization, ZOH discretization and the decoupled subsystems of both schemes."""

import ast
import inspect

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadmpc import QuadParams, Quadrotor, zoh
from quadmpc.errors import ParameterError, ShapeError
from quadmpc.model import dynamics, linearize, names
from quadmpc.model.linearize import SUBSYSTEMS, jacobians, subsystem, zoh_stack

THESIS = Quadrotor(QuadParams.preset("thesis"))
CF = Quadrotor(QuadParams.preset("crazyflie").replace(drag=(0.01, 0.02, 0.03)))


def numeric_jacobians(quad, x, w, h=1e-6):
    A = np.empty((12, 12))
    B = np.empty((12, 4))
    for i in range(12):
        e = np.zeros(12)
        e[i] = h
        A[:, i] = (quad.derivative(x + e, w) - quad.derivative(x - e, w)) / (2 * h)
    for j in range(4):
        e = np.zeros(4)
        e[j] = h
        B[:, j] = (quad.derivative(x, w + e) - quad.derivative(x, w - e)) / (2 * h)
    return A, B


def assert_jacobians_match(quad, x, w):
    A, B = quad.linearize(x, w)
    An, Bn = numeric_jacobians(quad, x, w)
    for ana, num in ((A, An), (B, Bn)):
        scale = max(1.0, np.max(np.abs(num)))
        np.testing.assert_allclose(ana, num, rtol=0, atol=1e-6 * scale)


@pytest.mark.parametrize("quad", [THESIS, CF], ids=["thesis", "crazyflie"])
def test_jacobians_at_hover_match_central_differences(quad):
    x0, w0 = quad.hover()
    assert_jacobians_match(quad, x0, w0)


angle = st.floats(-1.0, 1.0)
rate = st.floats(-3.0, 3.0)


@settings(max_examples=40, deadline=None)
@given(
    eul=st.tuples(angle, angle, st.floats(-3.0, 3.0)),
    rates=st.tuples(rate, rate, rate),
    vel=st.tuples(rate, rate, rate),
    w=st.tuples(*[st.floats(0.0, 1.0)] * 4),
)
def test_jacobians_at_random_points_match_central_differences(eul, rates, vel, w):
    x = np.zeros(12)
    x[3:6], x[6:9], x[9:12] = vel, eul, rates
    for quad in (THESIS, CF):
        assert_jacobians_match(quad, x, np.array(w))


def test_hover_linearization_signs():
    x0, w0 = THESIS.hover()
    A, _ = THESIS.linearize(x0, w0)
    g = THESIS.params.g
    assert A[3, 7] == pytest.approx(g)  # ẍ = +g θ
    assert A[4, 6] == pytest.approx(-g)  # ÿ = −g φ


def test_zoh_double_integrator_closed_form():
    T, b = 0.3, 2.5
    Ad, Bd = zoh([[0, 1], [0, 0]], [[0], [b]], T)
    np.testing.assert_allclose(Ad, [[1, T], [0, 1]], atol=1e-14)
    np.testing.assert_allclose(Bd, [[T**2 / 2 * b], [T * b]], atol=1e-14)


def test_zoh_errors():
    with pytest.raises(ShapeError, match="square"):
        zoh(np.zeros((2, 3)), np.zeros((2, 1)), 0.1)
    with pytest.raises(ShapeError, match=r"B: expected shape \(2, m\)"):
        zoh(np.zeros((2, 2)), np.zeros((3, 1)), 0.1)
    with pytest.raises(ParameterError, match="Ts"):
        zoh(np.zeros((2, 2)), np.zeros((2, 1)), -0.1)


def test_scheme1_inner_matches_3_18():
    s = subsystem(THESIS, "scheme1-inner", 0.1)
    assert s.states == ("vz", "phi", "theta", "psi", "p", "q", "r")
    B = s.B
    np.testing.assert_allclose(B[0], [3.5] * 4, rtol=1e-12)
    np.testing.assert_allclose(B[4], [0, 0.56, 0, -0.56], atol=1e-12)
    np.testing.assert_allclose(B[5], [-0.56, 0, 0.56, 0], atol=1e-12)
    np.testing.assert_allclose(B[6], [0.7333, -0.7333, 0.7333, -0.7333], atol=1e-4)
    np.testing.assert_allclose(B[1:4], 0, atol=1e-15)
    A = np.zeros((7, 7))
    A[1, 4] = A[2, 5] = A[3, 6] = 1.0
    np.testing.assert_allclose(s.A, A, atol=1e-15)
    # Absolute rotor commands: the affine term is gravity on ż, hover holds it.
    assert s.c[0] == pytest.approx(-THESIS.params.g)
    np.testing.assert_allclose(s.B @ s.u_trim + s.c, 0, atol=1e-12)


def test_scheme1_outer_matches_3_17_with_design_signs():
    s = subsystem(THESIS, "scheme1-outer", 0.3)
    g = THESIS.params.g
    A = np.zeros((5, 5))
    A[0, 1] = A[2, 3] = 1.0
    B = np.zeros((5, 3))
    B[1, 0], B[3, 1], B[4, 2] = g, -g, 1.0
    np.testing.assert_allclose(s.A, A, atol=1e-15)
    np.testing.assert_allclose(s.B, B, atol=1e-12)


@pytest.mark.parametrize(
    ("name", "b"),
    [("x", 9.8), ("y", -9.8), ("theta", 0.1), ("phi", 0.1), ("psi", 1 / 15), ("z", 1 / 8)],
)
def test_siso_loops_3_19_to_3_24(name, b):
    s = subsystem(THESIS, name, 0.1)
    np.testing.assert_allclose(s.A, [[0, 1], [0, 0]], atol=1e-15)
    np.testing.assert_allclose(s.B.ravel(), [0, b], rtol=1e-12, atol=1e-15)
    Ad, Bd = zoh(s.A, s.B, 0.1)
    np.testing.assert_allclose(s.Ad, Ad, atol=1e-14)
    np.testing.assert_allclose(s.Bd, Bd, atol=1e-14)


def test_z_loop_affine_gravity_and_disturbance_channel():
    s = subsystem(THESIS, "z", 0.1)
    g, T = THESIS.params.g, 0.1
    np.testing.assert_allclose(s.c, [0, -g], atol=1e-12)
    np.testing.assert_allclose(s.cd, [-g * T**2 / 2, -g * T], rtol=1e-12)
    # A constant az disturbance enters like gravity.
    np.testing.assert_allclose(s.Ed[:, 2], [T**2 / 2, T], rtol=1e-12)
    np.testing.assert_allclose(np.delete(s.Ed, 2, axis=1), 0, atol=1e-15)


def test_subsystem_discrete_model_predicts_the_nonlinear_plant_near_hover():
    """One step of the discrete SISO θ model equals the plant's θ step (small motion)."""
    s = subsystem(THESIS, "theta", 0.1)
    x0, w0 = THESIS.hover()
    U0 = THESIS.unmix(w0)
    U = U0 + np.array([0, 0, 0.05, 0])
    x = x0.copy()
    for _ in range(100):
        x = THESIS.step(x, THESIS.mix(U), 1e-3)
    pred = s.Ad @ np.zeros(2) + s.Bd @ [0.05] + s.cd
    np.testing.assert_allclose(x[[7, 10]], pred, rtol=1e-6, atol=1e-12)


def test_every_subsystem_builds_and_unknown_is_error():
    for name in SUBSYSTEMS:
        s = subsystem(THESIS, name, 0.1)
        assert s.Ad.shape == (len(s.states), len(s.states))
        assert s.Bd.shape == (len(s.states), len(s.inputs))
    with pytest.raises(ParameterError, match="unknown subsystem"):
        subsystem(THESIS, "roll", 0.1)


def _imports(tree):
    """(module, where) of every import: where is "module", "type-checking" or "nested"."""
    found = []

    def visit(node, where):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ImportFrom) and child.module:
                found.append((child.module, where))
            elif isinstance(child, ast.Import):
                found.extend((a.name, where) for a in child.names)
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                visit(child, "type-checking")
            else:
                visit(child, where if isinstance(child, ast.If) else "nested")

    visit(tree, "module")
    return found


def test_dynamics_and_linearize_import_each_other_only_one_way_at_module_level():
    dyn = _imports(ast.parse(inspect.getsource(dynamics)))
    lin = _imports(ast.parse(inspect.getsource(linearize)))
    for mods in (dyn, lin):
        assert ("quadmpc.model.names", "module") in mods
        # No deferred (function-level) imports of the model's modules.
        assert not [m for m, where in mods if where == "nested" and m.startswith("quadmpc")]
    assert ("quadmpc.model.linearize", "module") in dyn
    # linearize names Quadrotor for type checking only, never imports dynamics at run time.
    assert {where for m, where in lin if m == "quadmpc.model.dynamics"} <= {"type-checking"}


def test_name_tables_are_shared_and_re_exported():
    for name in (
        "STATE_NAMES",
        "ROTOR_NAMES",
        "INPUT_NAMES",
        "DISTURBANCE_NAMES",
        "NX",
        "NU",
        "ND",
    ):
        assert getattr(dynamics, name) is getattr(names, name)
    assert (names.NX, names.NU, names.ND) == (12, 4, 6)


@pytest.mark.parametrize("scale", [0.0, 0.05, 0.4, 3.0, 40.0])
def test_zoh_stack_is_zoh_of_each_model(scale):
    """Against :func:`zoh` (``scipy.linalg.expm``) model by model, from the small ``A·Ts``
    of a control tick (no squaring) to norms that need squarings."""
    rng = np.random.default_rng(7)
    A = scale * rng.normal(size=(6, 20, 20)) / 20
    B = scale * rng.normal(size=(6, 20, 4))
    Ad, Bd = zoh_stack(A, B, 0.5)
    for k in range(6):
        Ak, Bk = zoh(A[k], B[k], 0.5)
        tol = 1e-13 * max(1.0, np.abs(Ak).max(), np.abs(Bk).max())
        np.testing.assert_allclose(Ad[k], Ak, rtol=0, atol=tol)
        np.testing.assert_allclose(Bd[k], Bk, rtol=0, atol=tol)


def test_jacobians_of_several_points_are_each_points():
    """With leading dimensions (the nodes of a horizon) every point's Jacobians are the ones
    of that point alone."""
    rng = np.random.default_rng(3)
    x = rng.normal(size=(2, 5, 12))
    U = rng.normal(size=(2, 5, 4)) + np.array([CF.params.mass * 9.81, 0.0, 0.0, 0.0])
    A, B = jacobians(CF.params, x, U)
    assert A.shape == (2, 5, 12, 12) and B.shape == (2, 5, 12, 4)
    for i in range(2):
        for k in range(5):
            Ak, Bk = jacobians(CF.params, x[i, k], U[i, k])
            np.testing.assert_array_equal(A[i, k], Ak)
            np.testing.assert_array_equal(B[i, k], Bk)
