"""The true plant (4) and its RK4 step, compiled: the one home of the equations.

``heli_sim.model.rk4_step`` (the sim node, the emulated board, the batch loop) calls :func:`rk4` with the plant
packed by :func:`pack_plant`; the compiled batch loop (issue 31) calls it directly.  Floats in, floats out:
the yaw angle does not enter the dynamics, and a 4-vector's numpy calls would each pay their dispatch.
Compiled at import for one signature each and kept in numba's cache (``__pycache__``), as the IRLC step is:
``scripts/bootstrap.sh`` imports it at set-up, so no node compiles it on its first step.  heli_sim.model
imports it on first use, so what needs only the presets (a parameter check) does not import numba.
"""

from __future__ import annotations

import math

import numpy as np
from numba import float64, njit, types

__all__ = ["PLANT_FIELDS", "pack_params", "pack_plant", "terms", "nominal", "accel", "rk4", "segments",
           "TACH_FIELDS", "tach_update"]

#: The packed plant vector: PlantParams' numbers, k = 1 + c of dL = c L, and the disturbance (49).
PLANT_FIELDS = ("jp", "jy", "m", "l_cm", "g", "dp", "dy", "ksp", "kpp", "kpy", "kyp", "kyy", "k",
                "d_amplitude", "d_onset", "d_frequency", "d_end")
(JP, JY, M, LCM, G, DP, DY, KSP, KPP, KPY, KYP, KYY, K, DAMP, DON, DFREQ, DEND) = range(len(PLANT_FIELDS))


def pack_params(p, uncertainty: float = 0.0, amplitude: float = 0.0, onset: float = 0.0,
                frequency: float = 1.0, end: float = math.inf) -> np.ndarray:
    """heli_sim.model.PlantParams (and the true plant's uncertainty and disturbance) as the packed vector
    (order: :data:`PLANT_FIELDS`); by default the nominal model: no uncertainty, no disturbance."""
    return np.array([p.jp, p.jy, p.m, p.l_cm, p.g, p.dp, p.dy, p.ksp, p.kpp, p.kpy, p.kyp, p.kyy,
                     1.0 + uncertainty, amplitude, onset, frequency, end], dtype=np.float64)


def pack_plant(plant) -> np.ndarray:
    """A heli_sim.model.TruePlant as the packed vector."""
    d = plant.disturbance
    return pack_params(plant.params, plant.uncertainty, d.amplitude, d.onset, d.frequency, d.end)


_F = float64
_P = float64[:]


@njit(types.UniTuple(_F, 4)(_F, _F, _F, _P), fastmath=False, cache=True)
def terms(theta, theta_dot, phi_dot, P):
    """f1, f2, g1, g2 of eq. (3) (with the optional pitch stiffness ``ksp``)."""
    c = math.cos(theta)
    s = math.sin(theta)
    ml2 = P[M] * P[LCM] * P[LCM]
    f1 = P[JP] + ml2
    f2 = -P[M] * P[G] * P[LCM] * c - P[DP] * theta_dot - P[KSP] * theta - ml2 * s * c * phi_dot * phi_dot
    g1 = P[JY] + ml2 * c * c
    g2 = -P[DY] * phi_dot + 2.0 * ml2 * phi_dot * theta_dot * s * c
    return f1, f2, g1, g2


@njit(types.UniTuple(_F, 6)(_F, _F, _F, _P), fastmath=False, cache=True)
def nominal(theta, theta_dot, phi_dot, P):
    """``L(x)`` and ``B(x)`` of eq. (5) as ``(L0, L1, B00, B01, B10, B11)``."""
    f1, f2, g1, g2 = terms(theta, theta_dot, phi_dot, P)
    return f2 / f1, g2 / g1, P[KPP] / f1, P[KPY] / f1, P[KYP] / g1, P[KYY] / g1


@njit(types.UniTuple(_F, 2)(_F, _F, _F, _F, _F, _F, _P), fastmath=False, cache=True)
def accel(t, theta, theta_dot, phi_dot, vp, vy, P):
    """``x2_dot`` of the true plant (4): ``(1+c) L + B u + d(t)``; the disturbance (49) is 0 for ``t <= onset``,
    ``amplitude * [sin wt, cos wt]`` after, until ``end``."""
    f1, f2, g1, g2 = terms(theta, theta_dot, phi_dot, P)
    d0 = d1 = 0.0
    if not (t <= P[DON] or t > P[DEND] or P[DAMP] == 0.0):
        w = P[DFREQ] * t
        d0, d1 = P[DAMP] * math.sin(w), P[DAMP] * math.cos(w)
    k = P[K]
    return (k * f2 + P[KPP] * vp + P[KPY] * vy) / f1 + d0, (k * g2 + P[KYP] * vp + P[KYY] * vy) / g1 + d1


@njit(types.UniTuple(_F, 4)(_F, _F, _F, _F, _F, _F, _F, _F, _P), fastmath=False, cache=True)
def rk4(t, th, ph, thd, phd, vp, vy, h, P):
    """One classical Runge-Kutta step of length ``h`` with ``(vp, vy)`` held (ZOH): the new state as 4 floats."""
    a1, b1 = accel(t, th, thd, phd, vp, vy, P)  # k1 = [thd, phd, a1, b1]
    hh = 0.5 * h
    t2 = t + hh
    a2, b2 = accel(t2, th + hh * thd, thd + hh * a1, phd + hh * b1, vp, vy, P)
    thd2, phd2 = thd + hh * a1, phd + hh * b1  # k2 = [thd2, phd2, a2, b2]
    a3, b3 = accel(t2, th + hh * thd2, thd + hh * a2, phd + hh * b2, vp, vy, P)
    thd3, phd3 = thd + hh * a2, phd + hh * b2  # k3
    a4, b4 = accel(t + h, th + h * thd3, thd + h * a3, phd + h * b3, vp, vy, P)
    thd4, phd4 = thd + h * a3, phd + h * b3  # k4
    w = h / 6.0
    return (th + w * (thd + 2.0 * thd2 + 2.0 * thd3 + thd4),
            ph + w * (phd + 2.0 * phd2 + 2.0 * phd3 + phd4),
            thd + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
            phd + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4))


@njit(cache=True)
def segments(DT, X0, H, starts, P, out):
    """The plant simulated from each initial state ``X0[i]`` at sample ``starts[i]`` with the recorded inputs
    ``H[k]`` held over each step of length ``DT[k]`` (to the next sample; ZOH, no disturbance: what
    heli_sim.identify fits): ``out[i, j]`` the angles (pitch, yaw) ``j`` samples after the start."""
    for i in range(X0.shape[0]):
        th, ph, thd, phd = X0[i, 0], X0[i, 1], X0[i, 2], X0[i, 3]
        for j in range(out.shape[1]):
            out[i, j, 0], out[i, j, 1] = th, ph
            k = starts[i] + j
            if j + 1 < out.shape[1]:
                th, ph, thd, phd = rk4(0.0, th, ph, thd, phd, H[k, 0], H[k, 1], DT[k], P)


#: A tachometer's state (heli_sim.sensor.Tachometer; one row per encoder in the batch loop).
TACH_FIELDS = ("has_prev", "prev_t", "prev_counts", "has_edge", "edge_t", "direction", "interval")
(T_HAS_PREV, T_PREV_T, T_PREV_A, T_HAS_EDGE, T_EDGE_T, T_DIR, T_INTERVAL) = range(len(TACH_FIELDS))


@njit(_F(_F, _F, _F, _P), fastmath=False, cache=True)
def tach_update(t, counts_angle, timeout, S):
    """The period-measuring software tachometer (heli_sim.sensor's docstring): the rate at time ``t`` (counts/s)
    for the angle ``counts_angle`` (in counts, not floored); ``S`` its state (:data:`TACH_FIELDS`), updated."""
    if S[T_HAS_PREV] == 0.0:
        S[T_HAS_PREV], S[T_PREV_T], S[T_PREV_A] = 1.0, t, counts_angle
        return 0.0
    t0, a0 = S[T_PREV_T], S[T_PREV_A]
    S[T_PREV_T], S[T_PREV_A] = t, counts_angle
    c0, c1 = math.floor(a0), math.floor(counts_angle)
    if c1 != c0:
        d = 1.0 if c1 > c0 else -1.0
        last = c1 if d > 0 else c1 + 1  # the boundary crossed last
        t_last = t0 + (last - a0) / (counts_angle - a0) * (t - t0)
        t_before = t0 + (last - d - a0) / (counts_angle - a0) * (t - t0)
        if abs(c1 - c0) >= 2:
            S[T_INTERVAL] = t_last - t_before
        elif S[T_DIR] == d and S[T_HAS_EDGE] != 0.0:
            S[T_INTERVAL] = t_last - S[T_EDGE_T]
        else:
            S[T_INTERVAL] = math.inf  # a reversal or the first edge: no period yet
        S[T_HAS_EDGE], S[T_EDGE_T], S[T_DIR] = 1.0, t_last, d
    if S[T_HAS_EDGE] == 0.0 or t - S[T_EDGE_T] > timeout:
        return 0.0
    since = max(t - S[T_EDGE_T], 0.0)
    return S[T_DIR] / max(S[T_INTERVAL], since, 1e-9)
