"""Load the compiled kernels once in the campaign fork server (:mod:`quadmpc._forkserver`).

Importing this module flies a tenth of a second of ``thesis-fig-3.9``, which loads the
compiled code of the plant, the MPC step and the rotor allocation from numba's cache (about
0.5 s). The fork server imports it before it forks any worker, so that every worker starts
with that code instead of loading it on its first run.
"""

from __future__ import annotations

from quadmpc.io import load_scenario, simulate_scenario

simulate_scenario(load_scenario("thesis-fig-3.9", {"duration": 0.1}))
