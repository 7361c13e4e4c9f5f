"""Banks of channel observers with per-channel models and bandwidths (thesis 4.35–4.39).

The thesis runs one discrete ESO per channel with a common pole ``s_ESO = k_ESO·s_CL``
(4.23, 4.39). :class:`ChannelModel` describes one channel — input gain, known drag, what
is measured and its own bandwidth — and :func:`eso_bank` stacks the channels' ESOs into one
block-diagonal :class:`ObserverBank`, so a tick of all channels costs one small update.
:class:`ObserverBank` stacks any observers of this package sharing a form, e.g. Kalman
filters on the translational channels beside ESOs on the attitude channels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg

from quadmpc._validate import positive
from quadmpc.errors import ParameterError
from quadmpc.estimation._observer import AugmentedObserver, DiscreteLuenberger, Form, input_gain
from quadmpc.estimation.eso import DiscreteESO

Measured = Literal["position", "velocity"]
_MEASURED = ("position", "velocity")


@dataclass(frozen=True)
class ChannelModel:
    """One second-order channel ``ÿ = −drag·ẏ + b·u + f`` and the bandwidth of its ESO.

    Attributes
    ----------
    b : float
        Input gain, non-zero (units of ÿ per unit of u): g for x with input θ, −g for y
        with φ, 1/m for z with F (N), 1/I for an angle channel with its torque (N·m).
    bandwidth : float
        ω_o (rad/s), positive: every observer pole at ``s_ESO = −ω_o``, mapped to
        ``z = exp(−ω_o·Ts)`` (Section 4.5.3). The thesis' ``s_ESO = k_ESO·(−6/T_r)``
        (4.22–4.23) is ``ω_o = 6·k_ESO/T_r`` — 15 rad/s for k_ESO = 5, T_r = 2 s.
    drag : float
        Known linear damping c/m (1/s), non-negative; the ``−A[1, 1]`` of the channel's MPC
        model, so f̂ excludes what that model already predicts.
    measured : {"position", "velocity"}
        ``"position"``: the thesis' second-order ESO fed y (angle for an attitude
        channel), estimate ``[y, ẏ, f]``; ``"velocity"``: the first-order ESO fed ẏ,
        estimate ``[ẏ, f]``.
    """

    b: float
    bandwidth: float
    drag: float = 0.0
    measured: Measured = "position"

    def __post_init__(self) -> None:
        object.__setattr__(self, "b", input_gain(self.b, "b"))
        object.__setattr__(self, "bandwidth", positive(self.bandwidth, "bandwidth"))
        object.__setattr__(self, "drag", positive(self.drag, "drag", allow_zero=True))
        if self.measured not in _MEASURED:
            raise ParameterError(f"measured: expected one of {_MEASURED}, got {self.measured!r}")

    def observer(self, Ts: float, form: Form = "current", x0: object | None = None) -> DiscreteESO:
        """The channel's discrete ESO at sample time ``Ts`` (s)."""
        order = 2 if self.measured == "position" else 1
        return DiscreteESO(
            order, self.b, Ts, s_eso=-self.bandwidth, form=form, x0=x0, drag=self.drag
        )


def _split(observer: DiscreteLuenberger, k: int) -> int:
    """Number of physical states of a bank member (the rest of its estimate is d̂)."""
    if not isinstance(observer, DiscreteESO | AugmentedObserver):
        raise ParameterError(
            f"observers[{k}]: expected an ESO, Luenberger observer or Kalman filter, "
            f"got {type(observer).__name__}"
        )
    return observer.state.size


class ObserverBank(DiscreteLuenberger):
    """Independent observers run as one block-diagonal :class:`DiscreteLuenberger`.

    The bank's model and gain are ``blkdiag`` of the members'; its estimate, its
    measurement ``y`` and its input ``u_prev`` are the members' stacked in order. An update
    of the bank gives exactly the members' updates (the members themselves are not
    advanced: they only supply the design).

    Parameters
    ----------
    observers : sequence of DiscreteESO, DisturbanceObserver or DisturbanceKalmanFilter
        At least one, all in the same form. Their initial estimates form the bank's.
    """

    def __init__(self, observers: Sequence[DiscreteLuenberger]) -> None:
        members = tuple(observers)
        if not members:
            raise ParameterError("observers: give at least one observer")
        sizes = [_split(o, k) for k, o in enumerate(members)]
        forms = {o.form for o in members}
        if len(forms) != 1:
            raise ParameterError(f"observers: all must share one form, got {sorted(forms)}")
        A, B, C = (
            scipy.linalg.block_diag(*m) for m in zip(*(o.matrices for o in members), strict=True)
        )
        L = scipy.linalg.block_diag(*(o.gain for o in members))
        x0 = np.concatenate([o.initial_estimate for o in members])
        super().__init__(A, B, C, L, forms.pop(), x0)
        offsets = np.cumsum([0] + [o.initial_estimate.size for o in members])
        self._members = members
        self._state_index = np.concatenate(
            [np.arange(a, a + n) for a, n in zip(offsets[:-1], sizes, strict=True)]
        )
        self._disturbance_index = np.concatenate(
            [np.arange(a + n, b) for a, b, n in zip(offsets[:-1], offsets[1:], sizes, strict=True)]
        )

    @property
    def members(self) -> tuple[DiscreteLuenberger, ...]:
        """The observers the bank was built from, in order."""
        return self._members

    @property
    def state_index(self) -> np.ndarray:
        """Positions of the members' state estimates in the bank's estimate."""
        return self._state_index.copy()

    @property
    def disturbance_index(self) -> np.ndarray:
        """Positions of the members' disturbance estimates in the bank's estimate, e.g. to
        read them from the array :meth:`update_unchecked` returns."""
        return self._disturbance_index.copy()

    @property
    def state(self) -> np.ndarray:
        """The members' latest state estimates, stacked."""
        return self._x[self._state_index]

    @property
    def disturbance(self) -> np.ndarray:
        """The members' latest disturbance estimates, stacked (one f̂ per ESO channel)."""
        return self._x[self._disturbance_index]


def eso_bank(channels: Sequence[ChannelModel], Ts: float, form: Form = "current") -> ObserverBank:
    """The channels' ESOs (:meth:`ChannelModel.observer`) as one block-diagonal bank.

    Each channel keeps its own model (b, drag), measurement and bandwidth. A
    ``"position"`` channel without drag gets the thesis' closed-form gains (4.34) — for
    ``bandwidth = 15`` rad/s and ``Ts = 0.01`` s, β = [0.3624, 5.4153, 27.0258] (4.39).

    Parameters
    ----------
    channels : sequence of ChannelModel
    Ts : float
        Common sample time (s).
    form : {"current", "prediction"}

    Returns
    -------
    ObserverBank
        Measurement ``y``: each channel's position or velocity, in channel order; input:
        each channel's u; :attr:`~ObserverBank.disturbance`: each channel's f̂.
    """
    channels = tuple(channels)
    if not channels:
        raise ParameterError("channels: give at least one ChannelModel")
    for k, c in enumerate(channels):
        if not isinstance(c, ChannelModel):
            raise ParameterError(f"channels[{k}]: expected a ChannelModel, got {c!r}")
    return ObserverBank([c.observer(Ts, form) for c in channels])
