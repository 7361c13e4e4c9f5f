"""One BLAS thread for the small-matrix work of a run (issue 12, item 3).

Every matrix in a flight is small (at most a few hundred rows), so a second BLAS thread only
spins: after the controller's larger set-up products an idle OpenBLAS thread keeps the other
core busy for the rest of the run. :func:`one_blas_thread` limits the BLAS libraries loaded
in this process to one thread while its block runs and restores what was set before on
exit; the user's environment (``OPENBLAS_NUM_THREADS`` and the like) is not touched.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from functools import cache
from typing import Any

import numpy  # noqa: F401  (numpy's and scipy's BLAS are loaded before the list is made)
import scipy.linalg  # noqa: F401


@cache
def _controller() -> Any:
    # Listing the loaded libraries takes milliseconds; numpy's and scipy's BLAS are loaded
    # by the imports above, so one list per process covers them.
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def one_blas_thread() -> AbstractContextManager[Any]:
    """A context manager: BLAS limited to one thread inside, the previous limits after."""
    return _controller().limit(limits=1, user_api="blas")
