"""Hysteresis input quantizer, eq. (6), as a stateful per-channel object.

Levels ``u_i = rho**(1-i) * u_min`` (i = 1, 2, ...) with
``rho = (1 - delta) / (1 + delta)`` (the paper prints "(1 - rho/1 + rho)" for
delta; this is its inverse), outputs in ``U_h = {0, +-u_i, +-u_i (1+delta)}``.

Writing the output magnitudes as one ladder ``a_0 = 0, a_1 = u_1,
a_2 = u_1 (1+delta), a_3 = u_2, ...``, eq. (6) reads:

* rising ``|u|`` enters ``a_k`` when ``|u| > r_k`` with
  ``r_{2i-1} = u_i``, ``r_{2i} = u_i / (1-delta)``;
* falling ``|u|`` enters ``a_k`` when ``|u| >= f_k`` with
  ``f_{2i-1} = u_i / (1+delta)``, ``f_{2i} = u_i``; note ``r_k = f_{k+1}``.

Two readings of a sampled (6) are offered (docs/algorithm.md, "Quantizer"):

``relay`` (default)
    the output ``a_k`` is held while ``f_k <= |u| <= r_{k+1}`` (its band);
    on leaving the band upward the rising branch of (6) picks the new level,
    downward the falling branch does.  ``u_dot = 0`` holds, as (6) says.
``literal``
    each sample takes the rising branch if ``|u|`` grew since the last sample,
    the falling branch if it shrank, and holds if unchanged.

A sign change between samples is read as ``|u|`` falling through the dead
zone and rising again on the other side.  At start-up the output is 0.
``limit`` caps the output at the largest element of ``U_h`` not above it, so
the quantizer never outputs more than the input limit (it costs at most one
level, and (7) still holds for ``|u| <= limit``).
"""

from __future__ import annotations

import math
from bisect import bisect_right

import numpy as np

__all__ = ["HysteresisQuantizer", "QuantizerConfigError", "levels"]

#: Largest input magnitude the level table covers (V); beyond it the top level is held.
TABLE_MAX = 1.0e6
#: Section IV's quantizer: delta and u_min (V) of (6); the defaults of the node, batch and report.
DELTA = 0.025
U_MIN = 0.6
#: The reading of (6) used by default (module docstring).
MODE = "relay"
MODES = ("relay", "literal")


class QuantizerConfigError(ValueError):
    """Raised for quantizer parameters outside their allowed range."""


def _check(delta: float, u_min: float, limit: float, mode: str) -> None:
    if not (0.0 < delta < 1.0):
        raise QuantizerConfigError(f"delta must be in (0, 1), got {delta!r}")
    if not (0.0 < u_min < TABLE_MAX) or not math.isfinite(u_min):
        raise QuantizerConfigError(f"u_min must be in (0, {TABLE_MAX:g}), got {u_min!r}")
    if not (limit > 0.0):
        raise QuantizerConfigError(f"limit must be > 0 (inf for none), got {limit!r}")
    if mode not in MODES:
        raise QuantizerConfigError(f"mode must be 'relay' or 'literal', got {mode!r}")


def levels(delta: float, u_min: float, v_max: float = TABLE_MAX):
    """Ladder ``a``, rising thresholds ``r`` and falling thresholds ``f`` of (6).

    ``r[0] = f[0] = -inf`` so that level 0 is entered from below and never left downward.
    """
    rho = (1.0 - delta) / (1.0 + delta)
    n = int(math.ceil(math.log(v_max / u_min) / math.log(1.0 / rho))) + 1
    a, r, f = [0.0], [-math.inf], [-math.inf]
    for i in range(1, n + 1):
        ui = u_min * rho ** (1 - i)
        a += [ui, ui * (1.0 + delta)]
        r += [ui, ui / (1.0 - delta)]
        f += [ui / (1.0 + delta), ui]
    return a, r, f


class HysteresisQuantizer:
    """Per-channel hysteresis quantizer (6).

    Parameters
    ----------
    delta, u_min
        Quantization parameters of (6) (Section IV: 0.025 and 0.6 V).
    channels
        Number of independent channels (2: pitch and yaw rotors).
    mode
        ``"relay"`` or ``"literal"`` (see the module docstring).
    limit
        Output magnitude cap in V (``inf`` for none).
    """

    def __init__(self, delta: float = DELTA, u_min: float = U_MIN, channels: int = 2,
                 mode: str = MODE, limit: float = math.inf):
        _check(delta, u_min, limit, mode)
        self.delta = float(delta)
        self.u_min = float(u_min)
        self.mode = mode
        self.limit = float(limit)
        self.channels = int(channels)
        a, r, f = levels(self.delta, self.u_min)
        self._a, self._r, self._f = (np.array(v, dtype=np.float64) for v in (a, r, f))
        self._kmax = bisect_right(a, self.limit) - 1
        self._literal = int(mode == "literal")
        from .quantizer_kernel import quantize_channel  # numba, on first use: the constants' readers need not

        self._quantize = quantize_channel
        self.reset()

    def reset(self) -> None:
        """Back to the start-up state: output 0 on every channel."""
        self._k = np.zeros(self.channels, dtype=np.int64)  # ladder index of each channel's output
        self._sign = np.zeros(self.channels)  # sign of the output (0 while k = 0)
        self._prev = np.zeros(self.channels)  # previous input (literal mode)
        self._changes = np.zeros(self.channels, dtype=np.int64)  # how often each channel's output changed

    @property
    def changes(self) -> list[int]:
        """How often each channel's output changed since the start (or the last reset)."""
        return [int(c) for c in self._changes]

    def kernel_state(self) -> tuple:
        """The arguments of heli_control.quantizer_kernel.quantize_channel after the channel, as
        heli_control.batch_kernel.closed_loop takes them: ``(top index, literal)``, the ladder and its thresholds,
        the per-channel state arrays (this quantizer's own: updated in place)."""
        return (np.array((self._kmax, self._literal), dtype=np.float64), self._a, self._r, self._f, self._k,
                self._sign, self._prev, self._changes)

    def _step(self, ch: int, u: float) -> float:
        """One channel's H(u): heli_control.quantizer_kernel.quantize_channel (compiled; the rule's one home)."""
        if not math.isfinite(u):
            raise ValueError(f"quantizer input on channel {ch} is not finite: {u!r}")
        return self._quantize(u, ch, self._a, self._r, self._f, self._kmax, self._literal, self._k, self._sign,
                                self._prev, self._changes)

    def __call__(self, u) -> np.ndarray:
        """Quantize one sample ``u`` (one value per channel); returns ``H(u)``."""
        if len(u) != self.channels:
            raise ValueError(f"expected {self.channels} channels, got {len(u)}")
        return np.array([self._step(ch, float(u[ch])) for ch in range(self.channels)])
