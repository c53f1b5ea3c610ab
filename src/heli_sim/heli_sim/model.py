"""2-DOF helicopter dynamics, eqs. (1)-(5) of the paper, free of ROS.

State ``x = [theta, phi, theta_dot, phi_dot]`` (pitch, yaw in rad and rad/s),
input ``u = [V_p, V_y]`` (V, front/pitch rotor and rear/yaw rotor).

The true plant is ``x2_dot = L(x) + dL(x) + B(x) u + d(t)`` (4) with the
uncertainty ``dL = c * L`` (Section IV: case 1 ``c = -0.1``, case 2 ``c = -0.6``)
and the disturbance (49).  The controller's nominal model ``L(x), B(x)`` comes
from :func:`nominal_terms` with the same :class:`PlantParams`, so the dynamics
are written once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "VOLTAGE_LIMIT",
    "PlantParams",
    "PRESETS",
    "CASE_UNCERTAINTY",
    "Disturbance",
    "TruePlant",
    "nominal_terms",
    "nominal_terms_scalar",
    "f",
    "rk4_step",
    "make_plant",
]


#: The Aero 2 amplifiers' output range, +/-24 V (Aero 2 user manual, Table 2): the default input
#: limit of the controllers and the quantizer, and the most the driver may ever apply.
VOLTAGE_LIMIT = 24.0


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of eqs. (1)-(3).

    Torque constants are in N*m/V.  ``ksp`` is a pitch stiffness (N*m/rad)
    that the paper's model does not have (0 there) and Quanser's identified
    Aero 2 model uses instead of the gravity term.
    """

    name: str
    jp: float  # pitch inertia, kg m^2
    jy: float  # yaw inertia, kg m^2
    m: float  # body mass, kg (not given by the paper: Aero 2 manual, 1.07 kg)
    l_cm: float  # centre of mass to pivot, m
    g: float  # gravity, m/s^2 (paper prints 0.98)
    dp: float  # pitch viscous damping, N m s/rad (paper prints "N/V")
    dy: float  # yaw viscous damping, N m s/rad
    ksp: float  # pitch stiffness, N m/rad
    kpp: float  # pitch torque per front-rotor volt
    kpy: float  # pitch torque per rear-rotor volt
    kyp: float  # yaw torque per front-rotor volt
    kyy: float  # yaw torque per rear-rotor volt


_QUANSER_DT = 0.16743  # m, thrust displacement used with the identified gains

PRESETS: dict[str, PlantParams] = {
    # Section IV as printed (docs/algorithm.md, "Plant presets").
    "paper": PlantParams(
        name="paper", jp=0.0232, jy=0.0238, m=1.07, l_cm=0.0071, g=0.98,
        dp=0.0071, dy=0.022, ksp=0.0,
        kpp=0.0011, kpy=0.0022, kyp=-0.0027, kyy=0.0022,
    ),
    # Quanser's identified Aero 2 model (Quanser's Aero 2 lab guide / user manual):
    # Jp th'' + Dp th' + Ksp th = Dt (Kpp Vp + Kpy Vy), Jy ps'' + Dy ps' = Dt (Kyp Vp + Kyy Vy).
    # It has no gravity or centrifugal terms, hence l_cm = 0.
    "aero2": PlantParams(
        name="aero2", jp=0.0232, jy=0.0238, m=1.07, l_cm=0.0, g=9.81,
        dp=0.00199, dy=0.00192, ksp=0.00744,
        kpp=_QUANSER_DT * 0.00321, kpy=_QUANSER_DT * 0.00137,
        kyp=_QUANSER_DT * -0.00319, kyy=_QUANSER_DT * 0.00610,
    ),
}

#: ``c`` in ``dL = c * L`` for the paper's two cases (Section IV-A, IV-B).
CASE_UNCERTAINTY: dict[int, float] = {1: -0.1, 2: -0.6}


@dataclass(frozen=True)
class Disturbance:
    """Disturbance (49): 0 for ``t <= onset``, ``amplitude * [sin t, cos t]`` after (until ``end``: not in
    the paper, for the sweep's question whether the state comes back when the disturbance ends).

    Units are those of ``x2_dot`` (rad/s^2), as in (4).
    """

    amplitude: float = 2.0
    onset: float = 10.0
    frequency: float = 1.0  # rad/s
    end: float = math.inf

    def __call__(self, t: float) -> tuple[float, float]:
        if t <= self.onset or t > self.end or self.amplitude == 0.0:
            return (0.0, 0.0)
        w = self.frequency * t
        return (self.amplitude * math.sin(w), self.amplitude * math.cos(w))


@dataclass(frozen=True)
class TruePlant:
    """The simulated plant: nominal parameters, uncertainty ``c`` and disturbance."""

    params: PlantParams
    uncertainty: float = 0.0  # c in dL = c * L
    disturbance: Disturbance = field(default_factory=lambda: Disturbance(amplitude=0.0))


def _terms(theta: float, theta_dot: float, phi_dot: float, p: PlantParams):
    """f1, f2, g1, g2 of eq. (3) (with the optional stiffness ``ksp``)."""
    c = math.cos(theta)
    s = math.sin(theta)
    ml2 = p.m * p.l_cm * p.l_cm
    f1 = p.jp + ml2
    f2 = -p.m * p.g * p.l_cm * c - p.dp * theta_dot - p.ksp * theta - ml2 * s * c * phi_dot * phi_dot
    g1 = p.jy + ml2 * c * c
    g2 = -p.dy * phi_dot + 2.0 * ml2 * phi_dot * theta_dot * s * c
    return f1, f2, g1, g2


def nominal_terms_scalar(theta: float, theta_dot: float, phi_dot: float, p: PlantParams):
    """``L(x)`` and ``B(x)`` of eq. (5) as floats ``(L0, L1, B00, B01, B10, B11)``."""
    f1, f2, g1, g2 = _terms(theta, theta_dot, phi_dot, p)
    return f2 / f1, g2 / g1, p.kpp / f1, p.kpy / f1, p.kyp / g1, p.kyy / g1


def nominal_terms(x, p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Nominal ``L(x)`` (2,) and ``B(x)`` (2, 2) of eq. (5)."""
    l0, l1, b00, b01, b10, b11 = nominal_terms_scalar(float(x[0]), float(x[2]), float(x[3]), p)
    return np.array([l0, l1]), np.array([[b00, b01], [b10, b11]])


def _accel(t: float, theta: float, theta_dot: float, phi_dot: float, vp: float, vy: float, plant: TruePlant):
    """``x2_dot`` of the true plant (4): ``(1+c) L + B u + d(t)``, as two floats."""
    p = plant.params
    f1, f2, g1, g2 = _terms(theta, theta_dot, phi_dot, p)
    d0, d1 = plant.disturbance(t)
    k = 1.0 + plant.uncertainty
    return (k * f2 + p.kpp * vp + p.kpy * vy) / f1 + d0, (k * g2 + p.kyp * vp + p.kyy * vy) / g1 + d1


def f(t: float, x, u, plant: TruePlant) -> np.ndarray:
    """State derivative of the true plant (4): ``[x2, (1+c) L + B u + d(t)]``."""
    theta_dot, phi_dot = float(x[2]), float(x[3])
    acc = _accel(t, float(x[0]), theta_dot, phi_dot, float(u[0]), float(u[1]), plant)
    return np.array([theta_dot, phi_dot, *acc])


def rk4_step(t: float, x, u, h: float, plant: TruePlant) -> np.ndarray:
    """One classical Runge-Kutta step of length ``h`` with ``u`` held constant (ZOH).

    Written with floats (the yaw angle does not enter the dynamics): every numpy call on a
    4-vector pays its dispatch cost, and a step makes dozens (docs/performance.md).
    """
    th, ph, thd, phd = float(x[0]), float(x[1]), float(x[2]), float(x[3])
    vp, vy = float(u[0]), float(u[1])
    a1, b1 = _accel(t, th, thd, phd, vp, vy, plant)  # k1 = [thd, phd, a1, b1]
    hh = 0.5 * h
    t2 = t + hh
    a2, b2 = _accel(t2, th + hh * thd, thd + hh * a1, phd + hh * b1, vp, vy, plant)
    thd2, phd2 = thd + hh * a1, phd + hh * b1  # k2 = [thd2, phd2, a2, b2]
    a3, b3 = _accel(t2, th + hh * thd2, thd + hh * a2, phd + hh * b2, vp, vy, plant)
    thd3, phd3 = thd + hh * a2, phd + hh * b2  # k3
    a4, b4 = _accel(t + h, th + h * thd3, thd + h * a3, phd + h * b3, vp, vy, plant)
    thd4, phd4 = thd + h * a3, phd + h * b3  # k4
    w = h / 6.0
    return np.array([th + w * (thd + 2.0 * thd2 + 2.0 * thd3 + thd4),
                     ph + w * (phd + 2.0 * phd2 + 2.0 * phd3 + phd4),
                     thd + w * (a1 + 2.0 * a2 + 2.0 * a3 + a4),
                     phd + w * (b1 + 2.0 * b2 + 2.0 * b3 + b4)])


def make_plant(preset: str = "paper", case: int = 2, disturbance_amplitude: float | None = None,
               disturbance_onset: float = 10.0, uncertainty: float | None = None,
               disturbance_end: float = math.inf) -> TruePlant:
    """The Section IV plant for ``case`` (1 or 2) on a parameter preset; ``uncertainty`` (c in
    ``dL = c L``) replaces the case's when given (a sweep's).

    ``disturbance_amplitude`` defaults to the paper's 2 rad/s^2 on the paper
    preset and to :data:`AERO2_DISTURBANCE` on the aero2 preset, whose real
    torque constants cannot reject 2 rad/s^2 within 24 V (docs/algorithm.md).
    """
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    if case not in CASE_UNCERTAINTY:
        raise ValueError(f"case must be one of {sorted(CASE_UNCERTAINTY)}, got {case!r}")
    if disturbance_amplitude is None:
        disturbance_amplitude = 2.0 if preset == "paper" else AERO2_DISTURBANCE
    return TruePlant(
        params=PRESETS[preset],
        uncertainty=CASE_UNCERTAINTY[case] if uncertainty is None else uncertainty,
        disturbance=Disturbance(amplitude=disturbance_amplitude, onset=disturbance_onset, end=disturbance_end),
    )


#: Disturbance amplitude (rad/s^2) used with the aero2 preset by default.
AERO2_DISTURBANCE = 0.2

