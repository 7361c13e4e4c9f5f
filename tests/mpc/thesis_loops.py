"""The thesis' four MPC loops (Section 3.3.1 and Table 3.3), built from the nonlinear model.

Shared by the tests and ``benchmarks/bench_mpc.py``: the models come from
:func:`quadmpc.linearize.subsystem`, the weights and bounds from the thesis (DESIGN.md errata
4–5 for the units), each with a reference that makes constraints active.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from quadmpc.model.dynamics import Quadrotor
from quadmpc.model.linearize import subsystem
from quadmpc.model.params import QuadParams

DEG = np.pi / 180.0


@dataclass(frozen=True)
class Loop:
    """A plant model ``x+ = A x + B u + d``, the MPC settings, a reference and a start."""

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    d: np.ndarray | None
    r: np.ndarray
    x0: np.ndarray
    options: dict = field(default_factory=dict)

    def kwargs(self, **overrides: object) -> dict:
        """Keyword arguments of :class:`quadmpc.mpc.LinearMPC`."""
        return {"A": self.A, "B": self.B, "C": self.C, **self.options, **overrides}


def thesis_loops() -> dict[str, Loop]:
    """Pitch (theta), x, scheme-1 inner and scheme-1 outer loops."""
    quad = Quadrotor(QuadParams.preset("thesis"))
    prm = quad.params
    tau_max = prm.kf * prm.arm_length  # erratum 5: ±5.6 N·m
    loops = {}
    s = subsystem(quad, "theta", 0.1)
    loops["pitch"] = Loop(
        "pitch",
        s.Ad,
        s.Bd,
        np.array([[1.0, 0.0]]),
        None,
        np.array([8 * DEG]),
        np.zeros(2),
        {
            "N": 10,
            "Q": 1000.0,
            "R": 0.01,
            "u_min": -tau_max,
            "u_max": tau_max,
            "x_min": [-10 * DEG, -15 * DEG],
            "x_max": [10 * DEG, 15 * DEG],
        },
    )
    s = subsystem(quad, "x", 0.3)
    loops["x"] = Loop(
        "x",
        s.Ad,
        s.Bd,
        np.array([[1.0, 0.0]]),
        None,
        np.array([4.0]),
        np.zeros(2),
        {
            "N": 30,
            "Q": 10.0,
            "R": 1000.0,
            "u_min": -10 * DEG,
            "u_max": 10 * DEG,
            "x_min": [-5.0, -2.0],
            "x_max": [5.0, 2.0],
        },
    )
    s = subsystem(quad, "scheme1-inner", 0.1)
    C_in = np.zeros((4, 7))
    C_in[np.arange(4), np.arange(4)] = 1.0  # outputs ż, φ, θ, ψ
    ang, rate = 10 * DEG, 15 * DEG
    loops["inner"] = Loop(
        "inner",
        s.Ad,
        s.Bd,
        C_in,
        s.cd,
        np.array([0.5, 5 * DEG, -5 * DEG, 20 * DEG]),
        np.zeros(7),
        {
            "N": 10,
            "Q": np.diag([50.0, 150.0, 150.0, 0.01]),
            "R": 0.1,
            "u_min": prm.w_min,
            "u_max": prm.w_max,
            "x_min": [-1.0, -ang, -ang, -np.inf, -rate, -rate, -60 * DEG],
            "x_max": [1.0, ang, ang, np.inf, rate, rate, 60 * DEG],
        },
    )
    s = subsystem(quad, "scheme1-outer", 0.3)
    C_out = np.zeros((3, 5))
    C_out[[0, 1, 2], [0, 2, 4]] = 1.0  # outputs x, y, z
    loops["outer"] = Loop(
        "outer",
        s.Ad,
        s.Bd,
        C_out,
        None,
        np.array([3.0, -2.0, 2.0]),
        np.zeros(5),
        {
            "N": 30,
            "Q": np.diag([1.0, 1.0, 50.0]),
            "R": 100.0,
            "u_min": [-10 * DEG, -10 * DEG, -1.0],
            "u_max": [10 * DEG, 10 * DEG, 1.0],
            "x_min": [-5.0, -np.inf, -5.0, -np.inf, -1.0],
            "x_max": [5.0, np.inf, 5.0, np.inf, 4.0],
        },
    )
    return loops
