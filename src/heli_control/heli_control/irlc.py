"""Integral reinforcement learning control (IRLC), Sections II-E to II-G.

One class implements the paper's controller and, by switching parts off, the
ANNC and RLC baselines (docs/algorithm.md, "Baselines"):

* critic NN (15)-(25) with the threshold cost (16)/(18),
* IBLF virtual control and barrier term (26)-(33),
* action NN (36), (40), (41), control law (37), adaptive laws (38), (39),
* an input limit with anti-windup (docs/algorithm.md, "Input limit and anti-windup").

Every number the paper leaves open is a named field of :class:`IRLCParams`.  This module holds
the parameters and the state; the step itself is ``irlc_kernel.irlc_step`` (compiled; ``guarded_step`` makes
it all or nothing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from heli_sim.model import VOLTAGE_LIMIT, PlantParams, nominal_terms_scalar

from .irlc_kernel import EST_KAPPA, EST_ZETA, INTERNAL_LABELS, guarded_step, pack  # labels: the step's output layout
from .measurement_filter import MeasurementFilter
from .rbf import grid_centres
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
    voltage_limit: float = VOLTAGE_LIMIT
    anti_windup: bool = True
    # Not in the paper: the measurement's filters before the law (heli_control.measurement_filter; 0: off).
    angle_filter_bandwidth: float = 0.0  # rad/s, the complementary filter on the encoder angle
    velocity_filter_tau: float = 0.0  # s, the low-pass on the measured rate
    velocity_model_aid: bool = False  # the rate filter predicts with the nominal model under the last command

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
            raise ControllerConfigError("actor_counts and actor_half_ranges need 6 entries "
                                        "(X_a = [x1, x2, alpha1_dot])")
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
    "angle_filter_bandwidth": (0.0, 1e4, False), "velocity_filter_tau": (0.0, 10.0, False),
}

#: ANNC baseline: the same structure without the critic (docs/algorithm.md, "Baselines").
ANNC_OVERRIDES = {"use_critic": False}
#: RLC baseline: actor-critic with a continuous quadratic cost and no IBLF (docs/algorithm.md, "Baselines").
RLC_OVERRIDES = {"cost": "quadratic", "barrier": False}


def _estimate(index: int, doc: str) -> property:
    """One adaptive estimate of the controller's state vector, as a float attribute."""

    def get(self) -> float:
        return float(self._est[index])

    def set_(self, value: float) -> None:
        self._est[index] = value

    return property(get, set_, doc=doc)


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
        self.critic_centres = grid_centres(p.critic_counts, p.critic_half_ranges)  # n_c x 4, X_c = [x1, z1]
        self.actor_centres = grid_centres(p.actor_counts, p.actor_half_ranges)  # n_a x 6, X_a = [x1, x2, a1_dot]
        self._inv_w2 = (1.0 / (p.width_c * p.width_c), 1.0 / (p.width_a * p.width_a))  # widths are read-only
        self._packed = pack(p)
        self._filter = MeasurementFilter()
        self.reset()

    # -- parameters -----------------------------------------------------------------
    def set_params(self, params: IRLCParams) -> None:
        """Swap in a new parameter snapshot (applied at the next step, never half).

        The :data:`READ_ONLY` fields (network sizes, centres, widths, structural switches) are fixed
        at construction.
        """
        params.validate()
        for name in sorted(READ_ONLY):
            if getattr(params, name) != getattr(self.params, name):
                raise ControllerConfigError(f"{name} is read-only after start")
        self.params = params
        self._packed = pack(params)

    # -- state ------------------------------------------------------------------------
    def reset(self) -> None:
        p = self.params
        n_c, n_a = len(self.critic_centres), len(self.actor_centres)
        self.Wc = np.zeros((n_c, 2))  # critic weights, columns [pitch, yaw]: Q_hat = Wc' nu_c (20)
        self.Wa = np.zeros((n_a, 2))  # actor weights: W_a' nu_a of (36)
        self._est = np.array([p.kappa_0, p.zeta_0, 0.0])  # kappa_hat, zeta_hat, "nu_prev is set"
        self._nu_prev = np.zeros(n_c)  # critic basis of the previous step, for (22)
        self._nu = np.zeros(n_c + n_a)
        self._internals = np.zeros(len(INTERNAL_LABELS))
        self._filter.reset()
        self._accel = (0.0, 0.0)  # nominal acceleration under the last command (velocity_model_aid)
        # the learned state before the step, restored if the step produced anything non-finite
        self._saved = (self.Wc.copy(), self.Wa.copy(), self._nu_prev.copy(), self._est.copy())  # guarded_step scratch
        self.nonfinite = 0  # steps refused for a non-finite result (0 V returned, learning undone)

    kappa = _estimate(EST_KAPPA, "kappa-hat, its adaptive law (38)")
    zeta = _estimate(EST_ZETA, "zeta-hat, its adaptive law (39)")

    def internals(self) -> np.ndarray:
        """Values named by :data:`INTERNAL_LABELS` after the last update."""
        return self._internals.copy()

    # -- one control step -------------------------------------------------------------
    def update(self, t: float, dt: float, y, ref: Reference) -> np.ndarray:
        """One step of (37) and, if ``dt > 0``, of the learning laws; returns ``u`` (V).

        The maths is :func:`heli_control.irlc_kernel.irlc_step` (compiled); the nominal model
        comes from heli_sim.model, its one home.
        """
        p = self.params
        y = self._filter(np.asarray(y, dtype=float), float(dt), p.angle_filter_bandwidth, p.velocity_filter_tau,
                         self._accel if p.velocity_model_aid else None)
        lb = nominal_terms_scalar(float(y[0]), float(y[2]), float(y[3]), self.plant)
        # all or nothing: a non-finite command or learned state (a sum per array: NaN/inf anywhere, or an
        # overflow) puts the state back as it was
        u0, u1, ok = guarded_step(y, ref.xd, ref.xd_dot, ref.xd_ddot, float(dt), lb, self._packed,
                                  self.critic_centres, self._inv_w2[0], self.actor_centres, self._inv_w2[1],
                                  self.Wc, self.Wa, self._nu_prev, self._est, self._nu, self._internals, *self._saved)
        if not ok:
            self.nonfinite += 1
            u0 = u1 = 0.0  # 0 V: the plant's safe input (the driver's too), the learned state kept
        if p.velocity_model_aid:  # the nominal acceleration under this command, for the next step's filter
            l0, l1, b00, b01, b10, b11 = lb
            self._accel = (l0 + b00 * u0 + b01 * u1, l1 + b10 * u0 + b11 * u1)
        return np.array((u0, u1))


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
    "angle_filter_bandwidth": "complementary filter on the measured angle (encoder counts), rad/s (0: off; not in "
                              "the paper)",
    "velocity_filter_tau": "low-pass time constant on the measured rate, s (0: off; not in the paper)",
    "velocity_model_aid": "the rate filter predicts each step with the nominal model under the last command "
                          "(not in the paper)",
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
