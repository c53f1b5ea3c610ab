"""One sample of the hysteresis quantizer (6), compiled: the one home of the quantizer's rule.

:class:`heli_control.quantizer.HysteresisQuantizer` owns the level tables and the per-channel state arrays and
calls :func:`quantize_channel`; the compiled batch loop (issue 31) calls it directly.  The reading of (6) (relay
or literal) and the tables are explained in heli_control.quantizer.
"""

from __future__ import annotations

import numpy as np
from numba import float64, int64, njit

__all__ = ["quantize_channel"]


@njit(float64(float64, int64, float64[:], float64[:], float64[:], int64, int64, int64[:], float64[:], float64[:],
              int64[:]), fastmath=False, cache=True)
def quantize_channel(u, ch, a, r, f, kmax, literal, k_state, sign_state, prev_state, changes):
    """H(u) of channel ``ch`` for a finite ``u``; updates that channel's ladder index, sign, previous input and
    change count.  ``a``, ``r``, ``f``: the ladder and its rising and falling thresholds (quantizer.levels)."""
    v = abs(u)
    s = 1.0 if u > 0.0 else (-1.0 if u < 0.0 else 0.0)
    k = k_state[ch]
    prev = prev_state[ch]
    crossed = s != 0.0 and ((sign_state[ch] != 0.0 and s != sign_state[ch]) or (literal == 1 and prev * u < 0.0))
    if crossed:  # |u| went through the dead zone: rise again from 0
        k = np.searchsorted(r, v, side="left") - 1
    elif literal == 0:
        if k + 1 < r.size and v > r[k + 1]:
            k = np.searchsorted(r, v, side="left") - 1
        elif v < f[k]:
            k = np.searchsorted(f, v, side="right") - 1
    elif v > abs(prev):
        k = np.searchsorted(r, v, side="left") - 1
    elif v < abs(prev):
        k = np.searchsorted(f, v, side="right") - 1
    k = min(k, kmax)
    prev_state[ch] = u
    sign = s if k > 0 else 0.0
    if k != k_state[ch] or sign != sign_state[ch]:
        changes[ch] += 1
    k_state[ch] = k
    sign_state[ch] = sign
    return sign * a[k]
