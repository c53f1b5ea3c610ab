"""The plant's parameters from a recorded run, by simulation error (issue 28; no ROS): ``heli identify``'s maths.

**What the data determine.**  Eq. (4) without the disturbance, for each axis, is
``J_eff x1'' = -D x1' - K x1 + k1 V_p + k2 V_y + (gravity and Coriolis terms)`` with ``J_eff`` the pitch inertia
``Jp + m l_cm^2`` (yaw: ``Jy + m l_cm^2 cos^2 theta``).  Scaling every term of an axis by the same factor leaves
its motion unchanged, so voltages and angles determine each axis's coefficients **relative to its inertia** --
``Dp/Jp, Ksp/Jp, Kpp/Jp, Kpy/Jp`` and ``Dy/Jy, Kyp/Jy, Kyy/Jy`` -- and not the inertia itself.  The inertias, the
mass, ``l_cm`` and ``g`` are therefore fixed from the starting preset (the manual's numbers for an Aero 2), and the
seven coefficients :data:`ESTIMATED` are estimated given them; the ratios are reported too, as what the run
measured.

**How.**  The run is cut into segments of ``segment_s`` (1 s; never across a break in the stamps: a pause, the
next bag); on each the model is simulated from the recorded
voltages (held over each step, as the plant applies them) and its angles compared with the measured ones.  The
unknowns are the seven coefficients and each segment's initial state (so no derivative of the quantized angles is
ever taken: the encoder's steps cannot bias the damping), solved by ``scipy.optimize.least_squares`` with the
Jacobian's sparsity (a segment's residuals depend on its own initial state and the coefficients).  Measured
encoder angles (``floor`` of the counts) are moved up by half a count, their mean error.  Intervals: 95 % from the
Jacobian at the solution and the residuals' variance (they treat the residuals as independent, which the encoder's
rounding and a model error are not: read them as a lower bound on the uncertainty).  Validation: the identified
model simulated over the held-out part in segments of ``validate_s`` (5 s) from fitted initial states only, its
angles against the measured ones as NRMSE (RMS error / standard deviation of the measured angle) per axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .model import PlantParams

__all__ = ["ESTIMATED", "FIXED", "INERTIA_OF", "Estimate", "Identified", "identify", "simulate_segments"]

#: The coefficients estimated (PlantParams fields), and the inertia each is relative to.
ESTIMATED = ("dp", "ksp", "kpp", "kpy", "dy", "kyp", "kyy")
INERTIA_OF = {"dp": "jp", "ksp": "jp", "kpp": "jp", "kpy": "jp", "dy": "jy", "kyp": "jy", "kyy": "jy"}
#: Fixed from the starting preset: the data cannot tell them from the coefficients' scale.
FIXED = ("jp", "jy", "m", "l_cm", "g")


@dataclass(frozen=True)
class Estimate:
    name: str
    value: float
    half_width: float  # of the 95 % interval
    base: float  # the starting preset's value

    @property
    def interval(self) -> tuple[float, float]:
        return self.value - self.half_width, self.value + self.half_width


@dataclass
class Identified:
    params: PlantParams
    estimates: list[Estimate]
    fit_nrmse: tuple[float, float]  # pitch, yaw, on the fitted part (segments of segment_s)
    held_out_nrmse: tuple[float, float]  # on the held-out part (segments of validate_s)
    held_out: tuple[np.ndarray, np.ndarray, np.ndarray]  # t, measured angles, simulated angles (for the figure)
    steps: tuple[int, int]  # samples fitted, held out

    def ratio(self, name: str) -> tuple[float, float]:
        """A coefficient relative to its inertia and the half width of its interval (what the run measured)."""
        e = next(e for e in self.estimates if e.name == name)
        j = getattr(self.params, INERTIA_OF[name])
        return e.value / j, e.half_width / j


def simulate_segments(params: PlantParams, DT: np.ndarray, X0: np.ndarray, H: np.ndarray, starts: np.ndarray,
                      length: int) -> np.ndarray:
    """The angles (segments, length, 2) of the model from each ``X0[i]`` at sample ``starts[i]`` under ``H``,
    ``DT[k]`` the time from sample k to the next."""
    from .plant_kernel import pack_params, segments

    out = np.empty((len(X0), length, 2))
    c = np.ascontiguousarray
    segments(c(DT, dtype=np.float64), c(X0, dtype=np.float64), c(H, dtype=np.float64),
             np.asarray(starts, dtype=np.int64), pack_params(params), out)
    return out


#: A gap between samples longer than this many steps is a break (a pause, the next bag): never simulated across.
BREAK_STEPS = 25


def _starts(t: np.ndarray, T: float, lo: int, hi: int, length: int) -> np.ndarray:
    """Segment starts in samples [lo, hi): each segment ``length`` samples not across a break."""
    breaks = [lo, *(np.nonzero(np.diff(t[lo:hi]) > BREAK_STEPS * T)[0] + lo + 1), hi]
    out = [np.arange(a, b - length + 1, length - 1) for a, b in zip(breaks[:-1], breaks[1:])]
    return np.concatenate(out).astype(np.int64) if out else np.zeros(0, dtype=np.int64)


def _fit_states(params, DT, Y, V, H, starts, length, theta=None, scales=None):
    """Least squares over each segment's initial state (and, with ``theta``, the coefficients): returns the
    solution vector, the result and the residual function's layout."""
    from scipy.optimize import least_squares
    from scipy.sparse import lil_matrix

    n_seg, n_th = len(starts), 0 if theta is None else len(theta)
    x_scale = np.tile([1e-2, 1e-2, 1e-1, 1e-1], n_seg)  # rad, rad/s
    X0 = np.column_stack([Y[starts], V[starts]]).ravel()
    target = np.stack([Y[s:s + length] for s in starts])

    def model(z):
        p = params if theta is None else replace(params, **dict(zip(ESTIMATED, z[:n_th] * scales)))
        return simulate_segments(p, DT, (z[n_th:] * x_scale).reshape(n_seg, 4), H, starts, length)

    def residual(z):
        return (model(z) - target).ravel()

    sparsity = lil_matrix((n_seg * length * 2, n_th + 4 * n_seg), dtype=int)
    for i in range(n_seg):
        rows = slice(i * length * 2, (i + 1) * length * 2)
        sparsity[rows, :n_th] = 1
        sparsity[rows, n_th + 4 * i:n_th + 4 * i + 4] = 1
    z0 = np.concatenate([[] if theta is None else theta / scales, X0 / x_scale])
    res = least_squares(residual, z0, jac_sparsity=sparsity, method="trf", x_scale="jac", xtol=1e-10, ftol=1e-10,
                        max_nfev=200)
    return res, model, target


def _nrmse(sim: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    err = (sim - target).reshape(-1, 2)
    ref = target.reshape(-1, 2)
    return tuple(float(np.sqrt(np.mean(err[:, i] ** 2)) / max(np.std(ref[:, i]), 1e-12)) for i in range(2))


def identify(t: np.ndarray, angles: np.ndarray, rates: np.ndarray, voltages: np.ndarray, base: PlantParams,
             held_out: float = 0.25, segment_s: float = 1.0, validate_s: float = 5.0, encoder_counts=None,
             name: str = "identified") -> Identified:
    """The coefficients of :data:`ESTIMATED` from a run sampled at ``t`` (s): measured ``angles`` and ``rates``
    (n, 2), the applied ``voltages`` (n, 2; row k held until sample k + 1, over the stamps' spacing), the last
    ``held_out`` fraction kept for validation; ``encoder_counts`` (pitch, yaw counts per revolution) when the
    angles are the encoders' (floored counts), else None."""
    t, Y, V, H = (np.asarray(a, dtype=np.float64) for a in (t, angles, rates, voltages))
    if len(t) < 100 or not (Y.shape == V.shape == H.shape == (len(t), 2)):
        raise ValueError(f"identify: needs at least 100 samples of angles, rates and voltages, got {len(t)}")
    T = float(np.median(np.diff(t)))
    DT = np.append(np.diff(t), T)  # a late step (a loaded real-time loop) held its voltage longer
    if encoder_counts is not None:
        Y = Y + np.pi / np.asarray(encoder_counts, dtype=float)  # half a count: a floor's mean error
    n_fit = int(len(t) * (1.0 - held_out))
    length = max(int(round(segment_s / T)) + 1, 3)
    starts = _starts(t, T, 0, n_fit, length)
    if len(starts) < 3:
        raise ValueError(f"identify: fewer than 3 segments of {segment_s:g} s to fit on")
    theta0 = np.array([getattr(base, k) for k in ESTIMATED])
    scales = np.maximum(np.abs(theta0), 1e-4 * np.max(np.abs(theta0)))
    res, model, target = _fit_states(base, DT, Y, V, H, starts, length, theta0, scales)
    theta = res.x[:len(ESTIMATED)] * scales
    params = replace(base, name=name, **dict(zip(ESTIMATED, theta)))
    J = res.jac.toarray() if hasattr(res.jac, "toarray") else np.asarray(res.jac)
    dof = max(len(res.fun) - len(res.x), 1)
    cov = float(res.fun @ res.fun) / dof * np.linalg.pinv(J.T @ J)
    half = 1.96 * np.sqrt(np.maximum(np.diag(cov)[:len(ESTIMATED)], 0.0)) * scales
    estimates = [Estimate(k, float(v), float(h), float(b)) for k, v, h, b in zip(ESTIMATED, theta, half, theta0)]
    fit = _nrmse(model(res.x), target)
    vlen = max(int(round(validate_s / T)) + 1, 3)
    vstarts = _starts(t, T, n_fit, len(t), vlen)
    if len(vstarts) == 0:
        raise ValueError(f"identify: the held-out part has no stretch of {validate_s:g} s to validate on")
    vres, vmodel, vtarget = _fit_states(params, DT, Y, V, H, vstarts, vlen)
    sim = vmodel(vres.x)
    tt = np.concatenate([t[s:s + vlen] for s in vstarts])
    return Identified(params, estimates, fit, _nrmse(sim, vtarget), (tt, vtarget.reshape(-1, 2), sim.reshape(-1, 2)),
                      (n_fit, len(t) - n_fit))


def rounded(x: float, digits: int = 6) -> float:
    """``x`` to ``digits`` significant digits (for a preset file a person reads)."""
    return float(f"{x:.{digits}g}") if x and math.isfinite(x) else x
