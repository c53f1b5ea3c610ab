"""Desired trajectory of Section IV: ``x_d = [A_p sin(w t), A_y sin(w t)]``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Reference", "SineReference", "Rejoin"]


@dataclass(frozen=True)
class Reference:
    """One sample of the reference: ``x_d``, ``x_d_dot``, ``x_d_ddot`` (each (2,))."""

    xd: np.ndarray
    xd_dot: np.ndarray
    xd_ddot: np.ndarray


@dataclass(frozen=True)
class SineReference:
    """``x_d = e(t) * amplitude * sin(frequency * t)`` per axis (Section IV: pi/9, pi/12, 1 rad/s).

    ``e(t)`` is a smooth ramp-in ``(1 - cos(pi t / ramp)) / 2`` over the first ``ramp``
    seconds (0: none, the paper's reference, whose velocity jumps at t = 0).
    Its analytic derivatives feed ``alpha_1`` and ``alpha_1_dot`` (docs/algorithm.md, "Reference").
    """

    amplitude: tuple[float, float] = (math.pi / 9.0, math.pi / 12.0)
    frequency: float = 1.0
    ramp: float = 0.0

    def __call__(self, t: float) -> Reference:
        """The sample at ``t``: heli_control.loop_kernel.sine_reference (compiled, the one home)."""
        from .loop_kernel import sine_reference

        p0, p1, v0, v1, acc0, acc1 = sine_reference(t, self.amplitude[0], self.amplitude[1], self.frequency,
                                                    self.ramp)
        return Reference(xd=np.array((p0, p1)), xd_dot=np.array((v0, v1)), xd_ddot=np.array((acc0, acc1)))


@dataclass(frozen=True)
class Rejoin:
    """The bumpless way back after a stall (docs/algorithm.md, "After a stall"): the reference pauses where
    it was when the loop broke and resumes from the body's state.  From ``start`` its own time ``tau``
    advances at the rate ``S(s)``, ``s = (t - start) / duration``, from ``tau0`` (the reference's time at the
    last step before the gap), ``S`` the quintic smoothstep ``10 s^3 - 15 s^4 + 6 s^5``; the measured pose's
    ``offset`` from ``x_d(tau0)`` fades with ``1 - S`` and the measured ``velocity`` with
    ``b(s) = s (1 - s)^3`` (``b(0) = 0``, ``b'(0) = 1``, ``b = b' = b'' = 0`` at ``s = 1``):
    ``x_r = x_d(tau) + (1 - S) offset + duration b(s) velocity``.  So ``x_r`` starts where the body is, as
    fast as it moves (a braked body: at rest), its acceleration stays near the trajectory's own (a rig with
    weak rotors cannot chase a trajectory that ran on), and after ``duration`` the reference runs ``lag`` s
    behind the stamps' clock."""

    start: float
    tau0: float
    offset: tuple[float, float]
    duration: float
    velocity: tuple[float, float] = (0.0, 0.0)

    @property
    def lag(self) -> float:
        """Stamp time less reference time once rejoined (the pause plus half the ramp)."""
        return self.start - self.tau0 + 0.5 * self.duration

    def done(self, t: float) -> bool:
        return t >= self.start + self.duration

    def tau(self, t: float) -> float:
        if self.done(t):
            return t - self.lag
        s = max(t - self.start, 0.0) / self.duration
        return self.tau0 + self.duration * s ** 4 * (2.5 + s * (-3.0 + s))  # the integral of S

    def __call__(self, t: float, reference) -> Reference:
        """``x_r`` at ``t`` from ``reference`` (a function of its own time, e.g. :class:`SineReference`)."""
        ref = reference(self.tau(t))
        if self.done(t):
            return ref
        T = self.duration
        s = max(t - self.start, 0.0) / T
        r = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        r1 = 30.0 * s * s * (1.0 - s) * (1.0 - s) / T
        r2 = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (T * T)
        off, vel = np.asarray(self.offset, dtype=float), np.asarray(self.velocity, dtype=float)
        b, b1, b2 = s * (1.0 - s) ** 3, (1.0 - s) ** 2 * (1.0 - 4.0 * s), 6.0 * (1.0 - s) * (2.0 * s - 1.0) / T
        return Reference(xd=ref.xd + (1.0 - r) * off + T * b * vel, xd_dot=r * ref.xd_dot - r1 * off + b1 * vel,
                         xd_ddot=r1 * ref.xd_dot + r * r * ref.xd_ddot - r2 * off + b2 * vel)
