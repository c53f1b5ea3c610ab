"""Integral reinforcement learning control (IRLC), Sections II-E to II-G.

One class implements the paper's controller and, by switching parts off, the
ANNC and RLC baselines (paper-notes 14; docs/algorithm.md):

* critic NN (15)-(25) with the threshold cost (16)/(18),
* IBLF virtual control and barrier term (26)-(33),
* action NN (36), (40), (41), control law (37), adaptive laws (38), (39),
* an input limit with anti-windup (paper-notes 13).

Every number the paper leaves open is a named field of :class:`IRLCParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heli_sim.model import PlantParams, nominal_terms_scalar

from .rbf import RBFBasis, grid_centres
from .reference import Reference

__all__ = [
    "ControllerConfigError",
    "IRLCParams",
    "IRLCController",
    "INTERNAL_LABELS",
    "ANNC_OVERRIDES",
    "RLC_OVERRIDES",
]

INF = math.inf


class ControllerConfigError(ValueError):
    """A controller parameter outside its allowed range."""


@dataclass(frozen=True)
class IRLCParams:
    """Gains and design constants; defaults are Section IV's where it gives them."""

    # Gains of alpha_1 = -K1 z1 + xd_dot (32) and of xi (37); constraint bounds Kc (26).
    k1: tuple[float, float] = (10.0, 10.0)
    k2: tuple[float, float] = (8.0, 8.0)
    kc: tuple[float, float] = (0.368, 0.281)
    # Critic NN (15)-(25).
    cost: str = "threshold"  # "threshold" (16) or "quadratic" (RLC baseline)
    cost_threshold: float = 0.004  # e in (16), rad
    integration_interval: float = 0.002  # T in (15)-(18), s
    discount: float = 0.9  # varsigma in (15), per interval T (not given by the paper)
    critic_form: str = "standard"  # "standard" Bellman residual or "printed" (22)
    lambda_c: float = 4.0
    width_c: float = 1.0
    sigma_c: float = 0.1
    critic_counts: tuple[int, ...] = (4, 4, 2, 2)  # over X_c = [x1, z1], n_c = 64
    critic_half_ranges: tuple[float, ...] = (0.368, 0.281, 0.02, 0.02)
    use_critic: bool = True
    # Action NN (36), (40), (41).
    lambda_a: float = 20.0
    width_a: float = 1.0
    sigma_a: float = 0.1
    actor_counts: tuple[int, ...] = (4, 4, 2, 2, 2, 2)  # over X_a = [x1, x2, alpha1_dot], n_a = 256
    actor_half_ranges: tuple[float, ...] = (0.368, 0.281, 0.5, 0.5, 0.5, 0.5)
    # Adaptive laws (38), (39) and the control law (37).
    lambda_1: float = 10.0
    lambda_2: float = 10.0
    sigma_1: float = 0.1
    sigma_2: float = 0.1
    b1: float = 0.25
    delta_bar: float = 0.01  # small constant of (37) (not given by the paper)
    kappa_0: float = 1.0  # initial kappa_hat (not given)
    zeta_0: float = 0.0  # initial zeta_hat (not given)
    # IBLF: barrier term of xi (True) or the quadratic-Lyapunov cross term z1 (False, RLC).
    barrier: bool = True
    barrier_ratio_max: float = 0.995  # |x1i|/Kci is saturated here in the barrier term
    # Input limit applied to u before the quantizer (inf: the paper as printed).
    voltage_limit: float = 24.0
    anti_windup: bool = True

    def validate(self) -> "IRLCParams":
        """Raise :class:`ControllerConfigError` naming the first bad field."""
        for name, (lo, hi, lo_open) in _RANGES.items():
            value = getattr(self, name)
            for v in (value if isinstance(value, tuple) else (value,)):
                if not isinstance(v, (int, float)) or math.isnan(v) or v > hi or v < lo or (lo_open and v == lo):
                    lo_br = "(" if lo_open else "["
                    raise ControllerConfigError(f"{name} must be in {lo_br}{lo:g}, {hi:g}], got {value!r}")
        for name in ("k1", "k2", "kc"):
            if len(getattr(self, name)) != 2:
                raise ControllerConfigError(f"{name} must have 2 entries [pitch, yaw], got {getattr(self, name)!r}")
        if self.cost not in ("threshold", "quadratic"):
            raise ControllerConfigError(f"cost must be 'threshold' or 'quadratic', got {self.cost!r}")
        if self.critic_form not in ("standard", "printed"):
            raise ControllerConfigError(f"critic_form must be 'standard' or 'printed', got {self.critic_form!r}")
        if len(self.critic_counts) != 4 or len(self.critic_half_ranges) != 4:
            raise ControllerConfigError("critic_counts and critic_half_ranges need 4 entries (X_c = [x1, z1])")
        if len(self.actor_counts) != 6 or len(self.actor_half_ranges) != 6:
            raise ControllerConfigError("actor_counts and actor_half_ranges need 6 entries (X_a = [x1, x2, alpha1_dot])")
        if min(self.critic_counts + self.actor_counts) < 1:
            raise ControllerConfigError("centre counts must be >= 1")
        return self


# name: (low, high, low_is_open)
_RANGES: dict[str, tuple[float, float, bool]] = {
    "k1": (0.0, 1e4, True), "k2": (0.0, 1e4, True), "kc": (0.0, math.pi, True),
    "cost_threshold": (0.0, 1.0, True), "integration_interval": (0.0, 1.0, True),
    "discount": (0.0, 1.0 - 1e-12, True),
    "lambda_c": (0.0, 1e4, False), "width_c": (0.0, 1e3, True), "sigma_c": (0.0, 1e3, False),
    "lambda_a": (0.0, 1e4, False), "width_a": (0.0, 1e3, True), "sigma_a": (0.0, 1e3, False),
    "lambda_1": (0.0, 1e4, False), "lambda_2": (0.0, 1e4, False),
    "sigma_1": (0.0, 1e3, False), "sigma_2": (0.0, 1e3, False), "b1": (0.0, 1e3, True),
    "delta_bar": (0.0, 1e3, True), "kappa_0": (0.0, 1e3, False), "zeta_0": (0.0, 1e3, False),
    "barrier_ratio_max": (0.0, 0.999999, True), "voltage_limit": (0.0, INF, True),
    "critic_half_ranges": (0.0, 1e3, False), "actor_half_ranges": (0.0, 1e3, False),
}

#: ANNC baseline: the same structure without the critic (paper-notes 14).
ANNC_OVERRIDES = {"use_critic": False}
#: RLC baseline: actor-critic with a continuous quadratic cost and no IBLF (paper-notes 14).
RLC_OVERRIDES = {"cost": "quadratic", "barrier": False}

#: Labels of :meth:`IRLCController.internals`, in order.
INTERNAL_LABELS = (
    "z1_pitch", "z1_yaw", "z2_pitch", "z2_yaw", "kappa_hat", "zeta_hat",
    "q_hat_pitch", "q_hat_yaw", "critic_error_pitch", "critic_error_yaw",
    "actor_weight_norm", "critic_weight_norm", "saturated", "barrier_guard",
)


class IRLCController:
    """IRLC (and its ANNC/RLC variants) behind ``reset()`` / ``update(t, dt, y, ref)``.

    ``y = [theta, phi, theta_dot, phi_dot]`` is the measured state; ``dt`` the
    measured time since the previous update (0 on the first one: no learning).
    """

    def __init__(self, params: IRLCParams, plant: PlantParams, name: str = "irlc"):
        self.name = name
        self.plant = plant
        self.params = params.validate()
        p = self.params
        self.critic_basis = RBFBasis(grid_centres(p.critic_counts, p.critic_half_ranges), p.width_c)
        self.actor_basis = RBFBasis(grid_centres(p.actor_counts, p.actor_half_ranges), p.width_a)
        self._xc = np.zeros(4)
        self._xa = np.zeros(6)
        self.reset()

    # -- parameters -----------------------------------------------------------------
    def set_params(self, params: IRLCParams) -> None:
        """Swap in a new parameter snapshot (applied at the next step, never half).

        Network sizes, centres and widths are fixed at construction.
        """
        params.validate()
        fixed = ("critic_counts", "critic_half_ranges", "actor_counts", "actor_half_ranges",
                 "width_c", "width_a")
        for name in fixed:
            if getattr(params, name) != getattr(self.params, name):
                raise ControllerConfigError(f"{name} is read-only after start")
        self.params = params

    # -- state ------------------------------------------------------------------------
    def reset(self) -> None:
        p = self.params
        self.Wc = np.zeros((self.critic_basis.size, 2))
        self.Wa = np.zeros((self.actor_basis.size, 2))
        self.kappa = float(p.kappa_0)
        self.zeta = float(p.zeta_0)
        self._prev_nu_c: np.ndarray | None = None
        self._internals = np.zeros(len(INTERNAL_LABELS))

    def internals(self) -> np.ndarray:
        """Values named by :data:`INTERNAL_LABELS` after the last update."""
        return self._internals.copy()

    # -- one control step -------------------------------------------------------------
    def update(self, t: float, dt: float, y, ref: Reference) -> np.ndarray:
        """One step of (37) and, if ``dt > 0``, of the learning laws; returns ``u`` (V).

        Two-vectors are handled as floats (cheaper than numpy on length 2);
        only the networks use numpy.
        """
        p = self.params
        th, ph, thd, phd = float(y[0]), float(y[1]), float(y[2]), float(y[3])
        xd0, xd1 = float(ref.xd[0]), float(ref.xd[1])
        v0, v1 = float(ref.xd_dot[0]), float(ref.xd_dot[1])
        k10, k11 = p.k1
        z10, z11 = th - xd0, ph - xd1
        z20 = thd - (-k10 * z10 + v0)  # z2 = x2 - alpha_1, alpha_1 = -K1 z1 + xd_dot (32)
        z21 = phd - (-k11 * z11 + v1)
        a0 = -k10 * (thd - v0) + float(ref.xd_ddot[0])  # alpha_1_dot, analytic (paper-notes 9)
        a1 = -k11 * (phd - v1) + float(ref.xd_ddot[1])
        l0, l1, b00, b01, b10, b11 = nominal_terms_scalar(th, thd, phd, self.plant)

        guard = 0.0
        if p.barrier:  # K_ci^2 z_1i / (K_ci^2 - x_1i^2) of (33)/(37), guarded (paper-notes 10)
            r0, r1 = abs(th) / p.kc[0], abs(ph) / p.kc[1]
            if max(r0, r1) >= p.barrier_ratio_max:
                guard = 1.0
                r0, r1 = min(r0, p.barrier_ratio_max), min(r1, p.barrier_ratio_max)
            beta0, beta1 = z10 / (1.0 - r0 * r0), z11 / (1.0 - r1 * r1)
        else:  # quadratic Lyapunov function: the cross term is z1 itself
            beta0, beta1 = z10, z11

        xc = self._xc
        xc[0], xc[1], xc[2], xc[3] = th, ph, z10, z11
        nu_c = self.critic_basis(xc)
        xa = self._xa
        xa[0], xa[1], xa[2], xa[3], xa[4], xa[5] = th, ph, thd, phd, a0, a1
        nu_a = self.actor_basis(xa)

        if p.use_critic:
            q0, q1 = self.Wc.T @ nu_c  # Q_hat (20)
        else:
            q0 = q1 = 0.0
        wa0, wa1 = self.Wa.T @ nu_a
        tz0, tz1 = math.tanh(z20 / p.b1), math.tanh(z21 / p.b1)
        xi0 = l0 + wa0 + tz0 * self.zeta + beta0 + p.k2[0] * z20  # xi of (37)
        xi1 = l1 + wa1 + tz1 * self.zeta + beta1 + p.k2[1] * z21
        k2xx = self.kappa * self.kappa * (xi0 * xi0 + xi1 * xi1)
        gain = k2xx / math.sqrt(k2xx * (z20 * z20 + z21 * z21) + p.delta_bar * p.delta_bar)
        det = b00 * b11 - b01 * b10
        w0, w1 = gain * z20, gain * z21
        u0 = -(b11 * w0 - b01 * w1) / det  # u = -B^-1 z2 gain (37)
        u1 = -(-b10 * w0 + b00 * w1) / det

        peak = max(abs(u0), abs(u1))
        saturated = peak > p.voltage_limit
        if saturated:  # scale the vector: keep the direction (37) asks for
            s = p.voltage_limit / peak
            u0, u1 = u0 * s, u1 * s

        e_c = (0.0, 0.0)
        if dt > 0.0:
            e_c = self._learn(dt, (z10, z11), (z20, z21), z20 * xi0 + z21 * xi1,
                              z20 * tz0 + z21 * tz1, nu_c, nu_a, (q0, q1), saturated)
        self._prev_nu_c = nu_c

        out = self._internals
        out[0], out[1], out[2], out[3] = z10, z11, z20, z21
        out[4], out[5] = self.kappa, self.zeta
        out[6], out[7] = q0, q1
        out[8], out[9] = e_c
        out[10] = math.sqrt(float(np.vdot(self.Wa, self.Wa)))
        out[11] = math.sqrt(float(np.vdot(self.Wc, self.Wc)))
        out[12] = 1.0 if saturated else 0.0
        out[13] = guard
        return np.array([u0, u1])

    def _learn(self, dt, z1, z2, z2_xi, z2_tz, nu_c, nu_a, q_hat, saturated):
        """Euler step of (25), (41), (38), (39); returns the critic error e_c (22)."""
        p = self.params
        e_c = (0.0, 0.0)
        if p.use_critic and self._prev_nu_c is not None:
            gamma = p.discount ** (dt / p.integration_interval)
            scale = p.integration_interval * (gamma - 1.0) / math.log(p.discount)  # (18)
            if p.cost == "threshold":  # (16)
                pe = (scale * (abs(z1[0]) > p.cost_threshold), scale * (abs(z1[1]) > p.cost_threshold))
            else:  # continuous quadratic cost, normalised by e (RLC baseline)
                pe = (scale * (z1[0] / p.cost_threshold) ** 2, scale * (z1[1] / p.cost_threshold) ** 2)
            if p.critic_form == "standard":  # Q(t-T) = p_e + varsigma Q(t)
                dnu = gamma * nu_c - self._prev_nu_c
            else:  # (22) as printed
                dnu = nu_c - gamma * self._prev_nu_c
            ec0, ec1 = self.Wc.T @ dnu
            e_c = (ec0 + pe[0], ec1 + pe[1])
            self.Wc *= 1.0 - dt * p.lambda_c * p.sigma_c  # (25)
            self.Wc -= (dt * p.lambda_c) * np.multiply.outer(dnu, e_c)

        dkappa = p.lambda_1 * (z2_xi - p.sigma_1 * self.kappa)  # (38)
        dzeta = p.lambda_2 * (z2_tz - p.sigma_2 * self.zeta)  # (39)
        ea = (z2[0] + q_hat[0], z2[1] + q_hat[1])  # e_a of (40)
        if saturated and p.anti_windup:  # conditional integration: estimates may only shrink
            dWa = p.lambda_a * (np.multiply.outer(nu_a, ea) - p.sigma_a * self.Wa)
            self.Wa += dt * np.where(dWa * self.Wa < 0.0, dWa, 0.0)
            dkappa = dkappa if dkappa * self.kappa < 0.0 else 0.0
            dzeta = dzeta if dzeta * self.zeta < 0.0 else 0.0
        else:  # (41)
            self.Wa *= 1.0 - dt * p.lambda_a * p.sigma_a
            self.Wa += (dt * p.lambda_a) * np.multiply.outer(nu_a, ea)
        self.kappa += dt * dkappa
        self.zeta += dt * dzeta
        return e_c


#: Description of every IRLCParams field (the parameter spec's text) and the read-only set.
PARAM_DOCS: dict[str, str] = {
    "k1": "K1 of alpha_1 = -K1 z1 + xd_dot (32), [pitch, yaw]",
    "k2": "K2 of xi in the control law (37), [pitch, yaw]",
    "kc": "state bounds Kc of the IBLF (26), |x1i| < Kci, rad [pitch, yaw]",
    "cost": "instantaneous cost: threshold (16) or quadratic (RLC baseline)",
    "cost_threshold": "e of the threshold cost (16), rad",
    "integration_interval": "T of (15)-(18), s",
    "discount": "varsigma of (15), per interval T",
    "critic_form": "critic residual: standard Bellman or printed (22)",
    "lambda_c": "critic learning rate lambda_c (25)",
    "width_c": "critic RBF width (13)",
    "sigma_c": "critic leakage sigma_c (25)",
    "critic_counts": "critic centre grid points per input [x1p, x1y, z1p, z1y]",
    "critic_half_ranges": "critic centre grid half-ranges [x1p, x1y, z1p, z1y]",
    "use_critic": "critic on (IRLC) or off (ANNC)",
    "lambda_a": "actor learning rate lambda_a (41)",
    "width_a": "actor RBF width (13)",
    "sigma_a": "actor leakage sigma_a (41)",
    "actor_counts": "actor centre grid points per input [x1p, x1y, x2p, x2y, a1p, a1y]",
    "actor_half_ranges": "actor centre grid half-ranges [x1p, x1y, x2p, x2y, a1p, a1y]",
    "lambda_1": "kappa_hat rate lambda_1 (38)",
    "lambda_2": "zeta_hat rate lambda_2 (39)",
    "sigma_1": "kappa_hat leakage sigma_1 (38)",
    "sigma_2": "zeta_hat leakage sigma_2 (39)",
    "b1": "tanh width b1 of (37), (39)",
    "delta_bar": "small constant delta_bar of (37)",
    "kappa_0": "initial kappa_hat",
    "zeta_0": "initial zeta_hat",
    "barrier": "IBLF barrier term (True) or quadratic cross term z1 (False, RLC)",
    "barrier_ratio_max": "|x1i|/Kci is saturated here inside the barrier term",
    "voltage_limit": "input limit applied before the quantizer, V (inf: none)",
    "anti_windup": "freeze growth of adaptive estimates while saturated",
}
#: Fields fixed after start (network sizes, centres, widths, structural switches).
READ_ONLY = frozenset({"critic_counts", "critic_half_ranges", "actor_counts", "actor_half_ranges",
                       "width_c", "width_a", "cost", "critic_form", "use_critic", "barrier"})
#: Allowed values of the string fields.
CHOICES = {"cost": ("threshold", "quadratic"), "critic_form": ("standard", "printed")}


def param_range(name: str) -> tuple[float | None, float | None]:
    """Inclusive bounds of a numeric field for the parameter spec (validate() is exact)."""
    if name in _RANGES:
        lo, hi, _ = _RANGES[name]
        return lo, hi
    if name in ("critic_counts", "actor_counts"):
        return 1, 64
    return None, None
