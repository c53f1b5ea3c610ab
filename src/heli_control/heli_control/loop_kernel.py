"""The controller's parts around the IRLC step, compiled: the reference (Section IV's sine with its ramp-in),
the measurement filter (not in the paper), the whole IRLC update (filter, nominal model, guarded step, model
aid) and the PD law -- the one home of each, used by heli_control.reference, .measurement_filter, .irlc and .pd
and by the compiled batch loop (heli_control.batch_kernel).
"""

from __future__ import annotations

import math

from numba import boolean, float64, int64, njit, types

from heli_sim.plant_kernel import nominal

from .irlc_kernel import ANGLE_BANDWIDTH, MODEL_AID, VELOCITY_TAU, irlc_step

__all__ = ["sine_reference", "FILTER_FIELDS", "filter_step", "irlc_update", "STATE_INTERNALS", "multisine",
           "MULTISINE_COMPONENTS", "pd_law"]

_F = float64
_V = float64[:]
_M = float64[:, :]


@njit(types.UniTuple(_F, 6)(_F, _F, _F, _F, _F), fastmath=False, cache=True)
def sine_reference(t, a0, a1, w, ramp):
    """``x_d``, ``x_d_dot``, ``x_d_ddot`` of ``e(t) * amplitude * sin(w t)`` per axis, as (xd0, xd1, v0, v1, acc0,
    acc1); ``e(t) = (1 - cos(pi t / ramp)) / 2`` over the first ``ramp`` s (0: none)."""
    s, c = math.sin(w * t), math.cos(w * t)
    if 0.0 <= t < ramp:  # product rule with the envelope e(t)
        k = math.pi / ramp
        e, e1, e2 = 0.5 * (1.0 - math.cos(k * t)), 0.5 * k * math.sin(k * t), 0.5 * k * k * math.cos(k * t)
        p, v, acc = e * s, e1 * s + e * w * c, e2 * s + 2.0 * e1 * w * c - e * w * w * s
    else:
        p, v, acc = s, w * c, -w * w * s
    return a0 * p, a1 * p, a0 * v, a1 * v, a0 * acc, a1 * acc


#: The measurement filter's state: whether it started, the filtered angles and rates, the acceleration the
#: nominal model misses (model-aided).
FILTER_FIELDS = ("started", "q0", "q1", "v0", "v1", "d0", "d1")


@njit(boolean(_V, _F, _F, _F, boolean, _F, _F, _V, _V), fastmath=False, cache=True)
def filter_step(y, dt, angle_bandwidth, velocity_tau, aided, acc0, acc1, S, out):
    """One step of heli_control.measurement_filter (its docstring) on ``y = [theta, phi, theta_dot, phi_dot]``
    into ``out``; ``S`` its state (:data:`FILTER_FIELDS`), updated.  False: ``y`` passes as it is (the filter
    off, or its first measurement and one after a restart, which start its state); ``out`` is ``y`` then."""
    out[:] = y
    if angle_bandwidth <= 0.0 and velocity_tau <= 0.0:
        S[:] = 0.0
        return False
    if S[0] == 0.0 or dt <= 0.0:
        S[0], S[1], S[2], S[3], S[4], S[5], S[6] = 1.0, y[0], y[1], y[2], y[3], 0.0, 0.0
        return False
    if not aided:  # the first-order low-pass
        a = dt / (velocity_tau + dt) if velocity_tau > 0.0 else 1.0
        vf0, vf1 = S[3] + a * (y[2] - S[3]), S[4] + a * (y[3] - S[4])
    else:  # model-aided: predicted with the nominal acceleration and d, then pulled to the measured rate
        p0, p1 = S[3] + dt * (acc0 + S[5]), S[4] + dt * (acc1 + S[6])
        e0, e1 = y[2] - p0, y[3] - p1
        ka = min(2.0 * dt / velocity_tau, 1.0) if velocity_tau > 0.0 else 1.0
        kd = dt / (velocity_tau * velocity_tau) if velocity_tau > 0.0 else 0.0
        vf0, vf1 = p0 + ka * e0, p1 + ka * e1
        S[5], S[6] = S[5] + kd * e0, S[6] + kd * e1
    if angle_bandwidth > 0.0:
        qf0 = S[1] + dt * (vf0 + angle_bandwidth * (y[0] - S[1]))
        qf1 = S[2] + dt * (vf1 + angle_bandwidth * (y[1] - S[2]))
    else:
        qf0, qf1 = y[0], y[1]
    S[1], S[2], S[3], S[4] = qf0, qf1, vf0, vf1
    out[0], out[1], out[2], out[3] = qf0, qf1, vf0, vf1
    return True


#: Components of each rotor's multisine (:func:`multisine`).
MULTISINE_COMPONENTS = 8


@njit(_F(_F, _F, _F, _F, types.int64), fastmath=False, cache=True)
def multisine(t, amplitude, f_lo, f_hi, channel):
    """The identification signal added to rotor ``channel``'s command (V): :data:`MULTISINE_COMPONENTS` sines at
    frequencies spaced logarithmically over [f_lo, f_hi] Hz, the two rotors taking alternate frequencies of one
    grid (so their signals are uncorrelated and both columns of B are seen), Schroeder's phases (a low crest
    factor), the sum scaled to an RMS of amplitude / 2 and clipped to +-amplitude.  A function of time only: the
    graph and the batch loop add the same volts at the same stamp."""
    if amplitude <= 0.0:
        return 0.0
    n = 2 * MULTISINE_COMPONENTS
    a = amplitude * 0.5 * math.sqrt(2.0 / MULTISINE_COMPONENTS)  # RMS of the sum: amplitude / 2
    s = 0.0
    for k in range(MULTISINE_COMPONENTS):
        i = 2 * k + channel
        f = f_lo * (f_hi / f_lo) ** (i / (n - 1))
        s += a * math.sin(2.0 * math.pi * f * t - math.pi * k * (k - 1) / MULTISINE_COMPONENTS)
    return min(max(s, -amplitude), amplitude)


@njit(types.UniTuple(_F, 2)(_F, _V, _V, _V, _V, _V, _F, _V, _V), fastmath=False, cache=True)
def pd_law(t, y, xd, xd_dot, xd_ddot, gains, voltage_limit, P, out):
    """The PD baseline (heli_control.pd): ``u = B^-1 (-L + alpha_1_dot - z1 - K2 z2)``, the certainty-equivalent
    backstepping law, plus the identification signal (:func:`multisine`, for ``heli run --excite``), scaled as a
    vector into ``voltage_limit``; ``gains`` = (k1 pitch, k1 yaw, k2 pitch, k2 yaw, excitation amplitude V, its
    band's low and high end Hz), ``P`` the nominal model (heli_sim.plant_kernel); ``out`` gets z1, z2 and whether
    it saturated."""
    k10, k11, k20, k21 = gains[0], gains[1], gains[2], gains[3]
    th, ph, thd, phd = y[0], y[1], y[2], y[3]
    z10, z11 = th - xd[0], ph - xd[1]
    z20 = thd - (-k10 * z10 + xd_dot[0])  # z2 = x2 - alpha_1
    z21 = phd - (-k11 * z11 + xd_dot[1])
    a0 = -k10 * (thd - xd_dot[0]) + xd_ddot[0]  # alpha_1_dot
    a1 = -k11 * (phd - xd_dot[1]) + xd_ddot[1]
    l0, l1, b00, b01, b10, b11 = nominal(th, thd, phd, P)
    r0 = -l0 + a0 - z10 - k20 * z20  # u = B^-1 r
    r1 = -l1 + a1 - z11 - k21 * z21
    det = b00 * b11 - b01 * b10
    u0, u1 = (b11 * r0 - b01 * r1) / det, (-b10 * r0 + b00 * r1) / det
    if gains[4] > 0.0:
        u0 += multisine(t, gains[4], gains[5], gains[6], 0)
        u1 += multisine(t, gains[4], gains[5], gains[6], 1)
    peak = max(abs(u0), abs(u1))
    saturated = peak > voltage_limit
    if saturated:
        s = voltage_limit / peak
        u0, u1 = u0 * s, u1 * s
    out[0], out[1], out[2], out[3], out[4] = z10, z11, z20, z21, 1.0 if saturated else 0.0
    return u0, u1


_I = int64[:]
_UPDATE_SIGNATURE = types.Tuple((_F, _F, boolean))(_V, _F, _V, _V, _V, _V, _V, _V, _V, _M, _I, _F, _M, _I, _F, _M, _M,
                                                   _V, _V, _V, _V, _M, _M, _V, _V, _V)
#: The index of the controller's internals in heli_control.irlc.IRLCController.kernel_state() (irlc_update's
#: arguments after the reference).
STATE_INTERNALS = 15


@njit(_UPDATE_SIGNATURE, fastmath=False, cache=True)
def irlc_update(y, dt, xd, xd_dot, xd_ddot, Pn, c, S, accel, grid_c, n_grid_c, inv_wc2, grid_a, n_grid_a, inv_wa2,
                Wc, Wa, nu_prev, est, nu, out, Wc_saved, Wa_saved, nu_prev_saved, est_saved, yf):
    """One update of heli_control.irlc.IRLCController on the measured ``y``: the measurement filter (``S``, its
    state), the nominal model ``Pn`` (heli_sim.plant_kernel) at the filtered state, the all-or-nothing step
    (heli_control.irlc_kernel.irlc_step: the arguments from ``c`` on are its) and, with the model aid, the
    nominal acceleration under the command into ``accel`` for the next step's filter.  Returns ``(u0, u1, ok)``:
    0 V and False when the step came out non-finite (the learned state put back).  ``yf``: scratch (4,)."""
    aided = c[MODEL_AID] > 0.0
    filter_step(y, dt, c[ANGLE_BANDWIDTH], c[VELOCITY_TAU], aided, accel[0], accel[1], S, yf)
    lb = nominal(yf[0], yf[2], yf[3], Pn)
    u0, u1, ok = irlc_step(yf, xd, xd_dot, xd_ddot, dt, lb, c, grid_c, n_grid_c, inv_wc2, grid_a, n_grid_a, inv_wa2,
                           Wc, Wa, nu_prev, est, nu, out, Wc_saved, Wa_saved, nu_prev_saved, est_saved)
    if not ok:
        u0 = u1 = 0.0  # 0 V: the plant's safe input (the driver's too), the learned state kept
    if aided:
        l0, l1, b00, b01, b10, b11 = lb
        accel[0], accel[1] = l0 + b00 * u0 + b01 * u1, l1 + b10 * u0 + b11 * u1
    return u0, u1, ok
