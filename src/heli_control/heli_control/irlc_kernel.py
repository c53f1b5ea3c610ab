"""The IRLC step, compiled: control law (37), critic (18)/(22)/(25), actor (40)/(41), laws (38)/(39).

Why compiled: the step is about 60 small vector operations on 2- to 256-element arrays; as
numpy calls each pays its dispatch cost, as one numba function they do not (``heli bench``
measures the step; docs/performance.md has the figures).  The function is compiled at import
for one signature and kept in numba's cache (``__pycache__``), so only the first import on a
machine pays the compile time (``scripts/bootstrap.sh`` does it at set-up).

:class:`heli_control.irlc.IRLCController` owns the parameters and the state arrays and calls
:func:`irlc_step`; ``tests/test_irlc.py`` checks it against the equations written with numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import float64, int64, njit, types

__all__ = ["CFG_FIELDS", "ANGLE_BANDWIDTH", "VELOCITY_TAU", "MODEL_AID", "pack", "irlc_step",
           "EST_KAPPA", "EST_ZETA", "EST_HAS_PREV",
           "INTERNAL_LABELS"]

#: The numbers of IRLCParams the step reads, in the order of the packed vector ``c``.
CFG_FIELDS = ("k1_p", "k1_y", "k2_p", "k2_y", "kc_p", "kc_y", "cost_threshold", "integration_interval",
              "discount", "lambda_c", "sigma_c", "lambda_a", "sigma_a", "lambda_1", "lambda_2", "sigma_1",
              "sigma_2", "b1", "delta_bar", "barrier_ratio_max", "voltage_limit", "use_critic",
              "quadratic_cost", "printed_form", "barrier", "anti_windup", "angle_filter_bandwidth",
              "velocity_filter_tau", "velocity_model_aid")
(K1P, K1Y, K2P, K2Y, KCP, KCY, E, T, VARSIGMA, LAMBDA_C, SIGMA_C, LAMBDA_A, SIGMA_A, LAMBDA_1, LAMBDA_2,
 SIGMA_1, SIGMA_2, B1, DELTA_BAR, RATIO_MAX, U_LIMIT, USE_CRITIC, QUADRATIC, PRINTED, BARRIER,
 ANTI_WINDUP, ANGLE_BANDWIDTH, VELOCITY_TAU, MODEL_AID) = range(len(CFG_FIELDS))
#: Entries of the estimate vector ``est``.
EST_KAPPA, EST_ZETA, EST_HAS_PREV = 0, 1, 2
#: The step's output vector ``out`` (the controller's internals, /heli/controller/state), in order;
#: the indices below are taken from this tuple, so a label and the value written under it cannot part.
INTERNAL_LABELS = (
    "z1_pitch", "z1_yaw", "z2_pitch", "z2_yaw", "kappa_hat", "zeta_hat",
    "q_hat_pitch", "q_hat_yaw", "critic_error_pitch", "critic_error_yaw",
    "actor_weight_norm", "critic_weight_norm", "saturated", "barrier_guard",
)
(O_Z1P, O_Z1Y, O_Z2P, O_Z2Y, O_KAPPA, O_ZETA, O_QP, O_QY, O_ECP, O_ECY, O_WA, O_WC, O_SAT,
 O_GUARD) = (INTERNAL_LABELS.index(n) for n in INTERNAL_LABELS)


def pack(p) -> np.ndarray:
    """The packed parameter vector of an IRLCParams (order: :data:`CFG_FIELDS`)."""
    return np.array([p.k1[0], p.k1[1], p.k2[0], p.k2[1], p.kc[0], p.kc[1], p.cost_threshold,
                     p.integration_interval, p.discount, p.lambda_c, p.sigma_c, p.lambda_a, p.sigma_a,
                     p.lambda_1, p.lambda_2, p.sigma_1, p.sigma_2, p.b1, p.delta_bar, p.barrier_ratio_max,
                     p.voltage_limit, float(p.use_critic), float(p.cost == "quadratic"),
                     float(p.critic_form == "printed"), float(p.barrier), float(p.anti_windup),
                     p.angle_filter_bandwidth, p.velocity_filter_tau, float(p.velocity_model_aid)])


_V = float64[:]
_M = float64[:, :]
_I = int64[:]
_SIGNATURE = types.Tuple((float64, float64, types.boolean))(
    _V, _V, _V, _V, float64, types.UniTuple(float64, 6), _V, _M, _I, float64, _M, _I, float64, _M, _M, _V, _V, _V,
    _V, _M, _M, _V, _V)


@njit(fastmath=False, cache=True)
def _last4(x, P, n, j, s, inv_w2, out, i):
    """The Gaussians (13) of the centres under the partial sum ``s`` of |x - c|^2 over the dimensions before
    ``j``, walking the grid's dimensions j..j+3 (heli_control.rbf: ``P[k, :n[k]]`` dimension k's points, the last
    fastest) into ``out`` from index ``i``; returns the next index.  |x - c|^2 is summed over the dimensions in
    order, as for a list of centres, but each partial sum is shared by the centres it belongs to."""
    for a in range(n[j]):
        d = x[j] - P[j, a]
        s0 = s + d * d
        for b in range(n[j + 1]):
            d = x[j + 1] - P[j + 1, b]
            s1 = s0 + d * d
            for c in range(n[j + 2]):
                d = x[j + 2] - P[j + 2, c]
                s2 = s1 + d * d
                for e in range(n[j + 3]):
                    d = x[j + 3] - P[j + 3, e]
                    out[i] = math.exp(-inv_w2 * (s2 + d * d))
                    i += 1
    return i


@njit(fastmath=False, cache=True)
def _gaussians4(x, P, n, inv_w2, out):
    """nu_i = exp(-|x - c_i|^2 / w^2) of (13) for every centre c_i of a 4-dimensional grid (:func:`_last4`)."""
    _last4(x, P, n, 0, 0.0, inv_w2, out, 0)  # 0.0 + d * d is d * d: the sum starts as a list's would


@njit(fastmath=False, cache=True)
def _gaussians6(x, P, n, inv_w2, out):
    """:func:`_gaussians4` for a 6-dimensional grid: its first two dimensions, then :func:`_last4`."""
    i = 0
    for a in range(n[0]):
        d = x[0] - P[0, a]
        s0 = d * d
        for b in range(n[1]):
            d = x[1] - P[1, b]
            i = _last4(x, P, n, 2, s0 + d * d, inv_w2, out, i)


@njit(fastmath=False, cache=True)
def _sums(W):
    """``np.sum(W)`` and ``np.sum(W * W)``, in the same (C) order, in one pass and without a temporary."""
    s = s2 = 0.0
    for i in range(W.shape[0]):
        for j in range(W.shape[1]):
            s += W[i, j]
            s2 += W[i, j] * W[i, j]
    return s, s2


@njit(fastmath=False, cache=True)
def _copy(src, dst):
    """dst[...] = src for 2-d arrays of one shape (a plain loop: numba's slice assignment is slower)."""
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            dst[i, j] = src[i, j]


@njit(_SIGNATURE, fastmath=False, cache=True)
def irlc_step(y, xd, xd_dot, xd_ddot, dt, lb, c, grid_c, n_grid_c, inv_wc2, grid_a, n_grid_a, inv_wa2, Wc, Wa,
              nu_prev, est, nu, out, Wc_saved, Wa_saved, nu_prev_saved, est_saved):
    """One step, all or nothing: returns ``(u0, u1, ok)`` (V); learns if ``dt > 0``; writes the internals
    into ``out``.

    ``y = [theta, phi, theta_dot, phi_dot]``; ``lb = (L0, L1, B00, B01, B10, B11)`` the nominal
    model (5) at ``y``; ``c`` the packed parameters; ``grid_c, n_grid_c`` and ``grid_a, n_grid_a`` the networks'
    centre grids (heli_control.rbf.grid_table), ``inv_w*2`` 1 / width^2; ``Wc (n_c, 2)``, ``Wa (n_a, 2)``, ``nu_prev``
    (the previous critic basis), ``est = [kappa, zeta, has_prev]`` are updated in place; ``nu`` is
    scratch of length ``n_c + n_a``.  ``out`` follows :data:`INTERNAL_LABELS`.  If the command or the
    learned state (``Wc``, ``Wa``, ``est``) came out non-finite, the state is put back as it was before the
    step and ``ok`` is False (the caller sends 0 V); the ``*_saved`` arrays (the shapes of ``Wc``, ``Wa``,
    ``nu_prev``, ``est``) are its scratch.
    """
    th, ph, thd, phd = y[0], y[1], y[2], y[3]
    z10, z11 = th - xd[0], ph - xd[1]
    z20 = thd - (-c[K1P] * z10 + xd_dot[0])  # z2 = x2 - alpha_1, alpha_1 = -K1 z1 + xd_dot (32)
    z21 = phd - (-c[K1Y] * z11 + xd_dot[1])
    a0 = -c[K1P] * (thd - xd_dot[0]) + xd_ddot[0]  # alpha_1_dot, analytic (docs/algorithm.md, "Reference")
    a1 = -c[K1Y] * (phd - xd_dot[1]) + xd_ddot[1]
    l0, l1, b00, b01, b10, b11 = lb
    kappa, zeta = est[EST_KAPPA], est[EST_ZETA]

    guard = 0.0
    # K_ci^2 z_1i / (K_ci^2 - x_1i^2) of (33)/(37), guarded (docs/algorithm.md, "IBLF and virtual control")
    if c[BARRIER] > 0.0:
        r0, r1 = abs(th) / c[KCP], abs(ph) / c[KCY]
        if max(r0, r1) >= c[RATIO_MAX]:
            guard = 1.0
            r0, r1 = min(r0, c[RATIO_MAX]), min(r1, c[RATIO_MAX])
        beta0, beta1 = z10 / (1.0 - r0 * r0), z11 / (1.0 - r1 * r1)
    else:  # quadratic Lyapunov function: the cross term is z1 itself
        beta0, beta1 = z10, z11

    n_c = nu_prev.shape[0]
    nu_c, nu_a = nu[:n_c], nu[n_c:]
    _gaussians4((th, ph, z10, z11), grid_c, n_grid_c, inv_wc2, nu_c)  # X_c = [x1, z1]
    _gaussians6((th, ph, thd, phd, a0, a1), grid_a, n_grid_a, inv_wa2, nu_a)  # X_a = [x1, x2, alpha1_dot]
    q0 = q1 = wa0 = wa1 = 0.0
    if c[USE_CRITIC] > 0.0:
        for i in range(n_c):  # Q_hat = W_c' nu_c (20)
            q0 += Wc[i, 0] * nu_c[i]
            q1 += Wc[i, 1] * nu_c[i]
    for i in range(nu_a.shape[0]):
        wa0 += Wa[i, 0] * nu_a[i]
        wa1 += Wa[i, 1] * nu_a[i]

    tz0, tz1 = math.tanh(z20 / c[B1]), math.tanh(z21 / c[B1])
    xi0 = l0 + wa0 + tz0 * zeta + beta0 + c[K2P] * z20  # xi of (37)
    xi1 = l1 + wa1 + tz1 * zeta + beta1 + c[K2Y] * z21
    k2xx = kappa * kappa * (xi0 * xi0 + xi1 * xi1)
    gain = k2xx / math.sqrt(k2xx * (z20 * z20 + z21 * z21) + c[DELTA_BAR] * c[DELTA_BAR])
    det = b00 * b11 - b01 * b10
    w0, w1 = gain * z20, gain * z21
    u0 = -(b11 * w0 - b01 * w1) / det  # u = -B^-1 z2 gain (37)
    u1 = -(-b10 * w0 + b00 * w1) / det
    peak = max(abs(u0), abs(u1))
    saturated = peak > c[U_LIMIT]
    if saturated:  # scale the vector: keep the direction (37) asks for
        s = c[U_LIMIT] / peak
        u0, u1 = u0 * s, u1 * s

    # all or nothing: what the step changes is saved as it goes (in the loops that change it), and the
    # weights' sums (for the finiteness check) and squared norms are summed there too, in C order as np.sum
    # would: the same numbers without a pass of their own over the arrays
    est_saved[0], est_saved[1], est_saved[2] = est[0], est[1], est[2]
    wc_changed = wa_changed = False
    wc_sum = wa_sum = wc2 = wa2 = 0.0
    ec0 = ec1 = 0.0
    if dt > 0.0:
        wa_changed = True
        # Critic (25) on the integral Bellman residual e_c (22) with the cost p_e of (16)/(18).
        if c[USE_CRITIC] > 0.0 and est[EST_HAS_PREV] > 0.0:
            gamma = c[VARSIGMA] ** (dt / c[T])
            scale = c[T] * (gamma - 1.0) / math.log(c[VARSIGMA])  # (18)
            if c[QUADRATIC] > 0.0:  # continuous quadratic cost, normalised by e (RLC baseline)
                pe0, pe1 = scale * (z10 / c[E]) ** 2, scale * (z11 / c[E]) ** 2
            else:  # threshold cost (16)
                pe0 = scale if abs(z10) > c[E] else 0.0
                pe1 = scale if abs(z11) > c[E] else 0.0
            g_now, g_prev = (1.0, gamma) if c[PRINTED] > 0.0 else (gamma, 1.0)  # (22) as printed, or
            for i in range(n_c):  # the standard Bellman residual Q(t-T) = p_e + varsigma Q(t)
                dnu = g_now * nu_c[i] - g_prev * nu_prev[i]
                ec0 += Wc[i, 0] * dnu
                ec1 += Wc[i, 1] * dnu
            ec0, ec1 = ec0 + pe0, ec1 + pe1
            rate = dt * c[LAMBDA_C]
            leak = 1.0 - rate * c[SIGMA_C]
            wc_sum = wc2 = 0.0
            for i in range(n_c):
                dnu = g_now * nu_c[i] - g_prev * nu_prev[i]
                Wc_saved[i, 0], Wc_saved[i, 1] = Wc[i, 0], Wc[i, 1]
                Wc[i, 0] = Wc[i, 0] * leak - rate * dnu * ec0
                Wc[i, 1] = Wc[i, 1] * leak - rate * dnu * ec1
                wc_sum += Wc[i, 0]
                wc_sum += Wc[i, 1]
                wc2 += Wc[i, 0] * Wc[i, 0]
                wc2 += Wc[i, 1] * Wc[i, 1]
            wc_changed = True

        dkappa = c[LAMBDA_1] * ((z20 * xi0 + z21 * xi1) - c[SIGMA_1] * kappa)  # (38)
        dzeta = c[LAMBDA_2] * ((z20 * tz0 + z21 * tz1) - c[SIGMA_2] * zeta)  # (39)
        ea0, ea1 = z20 + q0, z21 + q1  # e_a of (40)
        if saturated and c[ANTI_WINDUP] > 0.0:  # conditional integration: estimates may only shrink
            for i in range(nu_a.shape[0]):
                d0 = c[LAMBDA_A] * (nu_a[i] * ea0 - c[SIGMA_A] * Wa[i, 0])
                d1 = c[LAMBDA_A] * (nu_a[i] * ea1 - c[SIGMA_A] * Wa[i, 1])
                Wa_saved[i, 0], Wa_saved[i, 1] = Wa[i, 0], Wa[i, 1]
                if d0 * Wa[i, 0] < 0.0:
                    Wa[i, 0] += dt * d0
                if d1 * Wa[i, 1] < 0.0:
                    Wa[i, 1] += dt * d1
                wa_sum += Wa[i, 0]
                wa_sum += Wa[i, 1]
                wa2 += Wa[i, 0] * Wa[i, 0]
                wa2 += Wa[i, 1] * Wa[i, 1]
            dkappa = dkappa if dkappa * kappa < 0.0 else 0.0
            dzeta = dzeta if dzeta * zeta < 0.0 else 0.0
        else:  # (41)
            rate = dt * c[LAMBDA_A]
            leak = 1.0 - rate * c[SIGMA_A]
            for i in range(nu_a.shape[0]):
                Wa_saved[i, 0], Wa_saved[i, 1] = Wa[i, 0], Wa[i, 1]
                Wa[i, 0] = Wa[i, 0] * leak + rate * nu_a[i] * ea0
                Wa[i, 1] = Wa[i, 1] * leak + rate * nu_a[i] * ea1
                wa_sum += Wa[i, 0]
                wa_sum += Wa[i, 1]
                wa2 += Wa[i, 0] * Wa[i, 0]
                wa2 += Wa[i, 1] * Wa[i, 1]
        est[EST_KAPPA] = kappa + dt * dkappa
        est[EST_ZETA] = zeta + dt * dzeta
    for i in range(n_c):
        nu_prev_saved[i] = nu_prev[i]
        nu_prev[i] = nu_c[i]
    est[EST_HAS_PREV] = 1.0

    out[O_Z1P], out[O_Z1Y], out[O_Z2P], out[O_Z2Y] = z10, z11, z20, z21
    out[O_KAPPA], out[O_ZETA] = est[EST_KAPPA], est[EST_ZETA]
    out[O_QP], out[O_QY], out[O_ECP], out[O_ECY] = q0, q1, ec0, ec1
    if not wc_changed:
        wc_sum, wc2 = _sums(Wc)
    if not wa_changed:
        wa_sum, wa2 = _sums(Wa)
    out[O_WA] = math.sqrt(wa2)
    out[O_WC] = math.sqrt(wc2)
    out[O_SAT] = 1.0 if saturated else 0.0
    out[O_GUARD] = guard
    # a non-finite command or learned state (a sum per array: NaN/inf anywhere, or an overflow): put it back
    ok = math.isfinite(u0 + u1) and math.isfinite(wc_sum + wa_sum + (est[0] + est[1] + est[2]))
    if not ok:
        if wc_changed:
            _copy(Wc_saved, Wc)
        if wa_changed:
            _copy(Wa_saved, Wa)
        for i in range(n_c):
            nu_prev[i] = nu_prev_saved[i]
        est[0], est[1], est[2] = est_saved[0], est_saved[1], est_saved[2]
    return u0, u1, ok
