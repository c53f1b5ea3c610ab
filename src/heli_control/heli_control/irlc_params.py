"""The IRLC controllers' parameters (no compiled code: what a parameter check needs, e.g. ``heli
param set`` before any DDS): :class:`IRLCParams` with its ranges, descriptions, read-only fields and choices,
and the ANNC / RLC baselines' switches.  The controller itself is :mod:`heli_control.irlc`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from heli_sim.model import VOLTAGE_LIMIT

__all__ = ["ControllerConfigError", "IRLCParams", "ANNC_OVERRIDES", "RLC_OVERRIDES", "PARAM_DOCS", "READ_ONLY",
           "CHOICES", "param_range"]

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
