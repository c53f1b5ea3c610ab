"""The batch closed loop, compiled: reference, sensor, controller, quantizer and plant, step after step, in one
numba function writing the trajectory arrays (issue 31).

Nothing here is a second copy of a model: each step calls the compiled functions the Python classes call --
heli_control.loop_kernel (reference, IRLC update, PD law), heli_control.quantizer_kernel (the quantizer's rule),
heli_sim.plant_kernel (the tachometer, the RK4 step of the true plant) -- in the order of the Python loop
(heli_control.experiment.run_python), and on the Python objects' own state arrays, so the objects end the run as
the Python loop leaves them.  ``tests/test_batch_kernel.py`` checks the two loops against each other.

The sensor's white angle noise draws from numpy's Generator and stays in Python: a run with it takes the Python
loop (heli_control.experiment.python_only says so).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from heli_sim.plant_kernel import rk4, tach_update

from .loop_kernel import STATE_INTERNALS, irlc_update, pd_law, sine_reference
from .quantizer_kernel import quantize_channel

__all__ = ["closed_loop", "OK", "NONFINITE_COMMAND"]

#: closed_loop's status: the run ended (or stopped at a non-finite state, as the Python loop does) ...
OK = 0
#: ... or a command was not finite (the quantizer refuses it: the Python loop raises); the channel is status - 1.
NONFINITE_COMMAND = 1


@njit(cache=True)
def _measure(t, x, sensor, tach0, tach1, y):
    """heli_sim.sensor.Sensor.measure without noise or delay into ``y``; ``sensor`` = (encoders, tachometer,
    pitch counts per rev, yaw counts per rev, tachometer timeout)."""
    if sensor[0] == 0.0:
        y[:] = x
        return
    for i in range(2):
        cpr = sensor[2 + i]
        ac = x[i] * cpr / (2.0 * math.pi)
        q = 2.0 * math.pi / cpr
        y[i] = math.floor(ac) * q
        if sensor[1] != 0.0:
            y[2 + i] = tach_update(t, ac, sensor[4], tach0 if i == 0 else tach1) * q
        else:
            y[2 + i] = x[2 + i]


@njit(cache=True)
def closed_loop(T, x0, reference, P, sensor, delay, tach0, tach1, quantizer, qa, qr, qf, qk, qsign, qprev, qchanges,
                pd, gains, vlim, irlc, X, XD, U, H, INT, Y):
    """Run ``X.shape[0]`` steps of period ``T`` from ``x0``; returns ``(steps written, status, non-finite steps)``.

    ``reference`` = (pitch amplitude, yaw amplitude, frequency, ramp) of heli_control.reference.SineReference;
    ``P`` the true plant (heli_sim.plant_kernel.pack_plant); ``sensor`` as :func:`_measure`, ``delay`` whole
    samples, ``tach0/1`` the tachometers' states; ``quantizer`` = (top ladder index, literal) with the ladder
    ``qa``, ``qr``, ``qf`` and its state arrays; ``pd`` selects the PD law (``gains``, ``vlim``, and the nominal
    model ``irlc[0]``), else ``irlc`` is heli_control.irlc.IRLCController.kernel_state().  Row ``k`` of ``X``
    (state), ``XD`` (x_d), ``U``, ``H`` (quantized), ``INT`` (internals) is time ``k T``; ``Y`` holds the
    measurements (the delay line)."""
    n = X.shape[0]
    x = x0.copy()
    xd, xd_dot, xd_ddot = np.empty(2), np.empty(2), np.empty(2)
    kmax, literal = np.int64(quantizer[0]), np.int64(quantizer[1])
    out = irlc[STATE_INTERNALS]  # the controller's internals (PD: its own below)
    pd_out = np.empty(INT.shape[1])
    nonfinite = 0
    for k in range(n):
        t = k * T
        xd[0], xd[1], xd_dot[0], xd_dot[1], xd_ddot[0], xd_ddot[1] = sine_reference(
            t, reference[0], reference[1], reference[2], reference[3])
        _measure(t, x, sensor, tach0, tach1, Y[k])
        y = Y[max(k - delay, 0)]
        dt = T if k else 0.0
        if pd:
            u0, u1 = pd_law(t, y, xd, xd_dot, xd_ddot, gains, vlim, irlc[0], pd_out)
            INT[k] = pd_out
        else:
            u0, u1, ok = irlc_update(y, dt, xd, xd_dot, xd_ddot, *irlc)
            if not ok:
                nonfinite += 1
            INT[k] = out
        U[k, 0], U[k, 1] = u0, u1
        if not math.isfinite(u0):
            return k, NONFINITE_COMMAND, nonfinite
        h0 = quantize_channel(u0, 0, qa, qr, qf, kmax, literal, qk, qsign, qprev, qchanges)
        if not math.isfinite(u1):
            return k, NONFINITE_COMMAND + 1, nonfinite
        h1 = quantize_channel(u1, 1, qa, qr, qf, kmax, literal, qk, qsign, qprev, qchanges)
        X[k] = x
        XD[k] = xd
        H[k, 0], H[k, 1] = h0, h1
        if not math.isfinite(x[0] + x[1] + x[2] + x[3]):  # as the Python loop: the row kept, then stop
            return k + 1, OK, nonfinite
        x[0], x[1], x[2], x[3] = rk4(t, x[0], x[1], x[2], x[3], h0, h1, T, P)
    return n, OK, nonfinite
