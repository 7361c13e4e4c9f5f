"""Names and sizes of the model's signals, shared by every module of :mod:`quadmpc.model`.

Kept apart from :mod:`~quadmpc.model.dynamics` and :mod:`~quadmpc.model.linearize` so that
both import them at module level without importing each other (no cycle);
``quadmpc.model.dynamics`` re-exports them.

* state (thesis 2.23, with body rates, docs/conventions.md):
  ``[x, y, z, vx, vy, vz, φ, θ, ψ, p, q, r]``;
* rotor commands ``w_i = ω_i²`` (normalized, thesis 2.16–2.17);
* body inputs ``U = [F, τx, τy, τz]`` (thesis 2.24);
* disturbances: world linear accelerations and body angular accelerations.
"""

from __future__ import annotations

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
ROTOR_NAMES = ("w1", "w2", "w3", "w4")
INPUT_NAMES = ("F", "tau_x", "tau_y", "tau_z")
DISTURBANCE_NAMES = ("ax", "ay", "az", "alpha_x", "alpha_y", "alpha_z")
NX, NU, ND = len(STATE_NAMES), len(ROTOR_NAMES), len(DISTURBANCE_NAMES)

__all__ = ["DISTURBANCE_NAMES", "INPUT_NAMES", "ND", "NU", "NX", "ROTOR_NAMES", "STATE_NAMES"]
