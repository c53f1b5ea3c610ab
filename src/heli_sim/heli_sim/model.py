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
from functools import cached_property

import numpy as np


__all__ = [
    "VOLTAGE_LIMIT",
    "PlantParams",
    "CASE_UNCERTAINTY",
    "Disturbance",
    "TruePlant",
    "nominal_terms",
    "nominal_terms_scalar",
    "f",
    "rk4_step",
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

    @cached_property
    def packed(self):
        """The nominal model as heli_sim.plant_kernel's packed vector (no uncertainty, no disturbance)."""
        return _kernel().pack_params(self)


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

    @cached_property
    def packed(self):
        """The true plant as heli_sim.plant_kernel's packed vector."""
        return _kernel().pack_plant(self)


def _kernel():
    """heli_sim.plant_kernel, imported on first use (numba: what needs only the presets does not pay it)."""
    from . import plant_kernel

    return plant_kernel


def nominal_terms_scalar(theta: float, theta_dot: float, phi_dot: float, p: PlantParams):
    """``L(x)`` and ``B(x)`` of eq. (5) as floats ``(L0, L1, B00, B01, B10, B11)`` (heli_sim.plant_kernel)."""
    return _kernel().nominal(theta, theta_dot, phi_dot, p.packed)


def nominal_terms(x, p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Nominal ``L(x)`` (2,) and ``B(x)`` (2, 2) of eq. (5)."""
    l0, l1, b00, b01, b10, b11 = nominal_terms_scalar(float(x[0]), float(x[2]), float(x[3]), p)
    return np.array([l0, l1]), np.array([[b00, b01], [b10, b11]])


def f(t: float, x, u, plant: TruePlant) -> np.ndarray:
    """State derivative of the true plant (4): ``[x2, (1+c) L + B u + d(t)]``."""
    theta_dot, phi_dot = float(x[2]), float(x[3])
    acc = _kernel().accel(t, float(x[0]), theta_dot, phi_dot, float(u[0]), float(u[1]), plant.packed)
    return np.array([theta_dot, phi_dot, *acc])


def rk4_step(t: float, x, u, h: float, plant: TruePlant) -> np.ndarray:
    """One classical Runge-Kutta step of length ``h`` with ``u`` held constant (ZOH); the step is
    heli_sim.plant_kernel.rk4 (compiled: the one home of the equations)."""
    return np.array(_kernel().rk4(t, float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(u[0]), float(u[1]),
                                  h, plant.packed))
