"""What the controller makes of a measurement before the control law, free of ROS: not in the paper
(docs/algorithm.md, "Sensing", mitigation).

The Aero 2's encoders move the measured angle in counts of 2.2 / 1.5 mrad, and the law (37) is a
unit-vector control along -z2 (z2 holds K1 z1): one count moves u by volts (issue 15).  Two
first-order stages, each off at 0, and the rate stage's model aid:

* ``velocity_tau`` (s): a low-pass filter on the measured rate (the software tachometer is quantized
  and late at low speed), ``v_f += a (v - v_f)``, ``a = dt / (tau + dt)``;
* ``angle_bandwidth`` (rad/s): a complementary filter on the angle, ``q_f += dt (v_f + l (q - q_f))``:
  the rate integrated between counts, pulled to the encoder with bandwidth ``l`` -- a low-pass of the
  encoder plus a high-pass of the integrated rate, so a true angle passes without lag or gain while a
  count's step is spread over ~1/l s;
* ``accel`` given (the controller's ``velocity_model_aid``): the rate stage becomes a model-aided
  observer -- each step predicted with the nominal acceleration under the last command plus ``d``,
  what the model missed so far, then pulled to the measured rate: ``e = v - v_p``,
  ``v_f = v_p + min(2 dt / tau, 1) e``, ``d += dt / tau^2 e`` (critically damped at 1/tau).  A plain
  low-pass lags a changing rate by tau; this does not, so tau can average the tachometer's low-speed
  steps.

The first measurement, and one after ``dt <= 0`` (a restart), is passed through and starts the state.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MeasurementFilter"]


class MeasurementFilter:
    """The two stages of the module docstring on ``y = [theta, phi, theta_dot, phi_dot]``."""

    def __init__(self):
        self._q = None  # filtered angles
        self._v = None  # filtered rates
        self._d = (0.0, 0.0)  # the acceleration the nominal model misses (model-aided)

    def reset(self) -> None:
        self._q = self._v = None
        self._d = (0.0, 0.0)

    def __call__(self, y: np.ndarray, dt: float, angle_bandwidth: float, velocity_tau: float,
                 accel: tuple[float, float] | None = None) -> np.ndarray:
        if angle_bandwidth <= 0.0 and velocity_tau <= 0.0:
            self.reset()
            return y
        q, v = (float(y[0]), float(y[1])), (float(y[2]), float(y[3]))
        if self._q is None or dt <= 0.0:
            self._q, self._v, self._d = q, v, (0.0, 0.0)
            return y
        if accel is None:  # the first-order low-pass
            a = dt / (velocity_tau + dt) if velocity_tau > 0.0 else 1.0
            vf = tuple(self._v[i] + a * (v[i] - self._v[i]) for i in range(2))
        else:  # model-aided: predicted with the nominal acceleration and d, then pulled to the measured rate
            d = self._d
            pred = tuple(self._v[i] + dt * (accel[i] + d[i]) for i in range(2))
            e = tuple(v[i] - pred[i] for i in range(2))
            ka = min(2.0 * dt / velocity_tau, 1.0) if velocity_tau > 0.0 else 1.0
            kd = dt / (velocity_tau * velocity_tau) if velocity_tau > 0.0 else 0.0
            vf = tuple(pred[i] + ka * e[i] for i in range(2))
            self._d = tuple(d[i] + kd * e[i] for i in range(2))
        if angle_bandwidth > 0.0:
            qf = tuple(self._q[i] + dt * (vf[i] + angle_bandwidth * (q[i] - self._q[i])) for i in range(2))
        else:
            qf = q
        self._q, self._v = qf, vf
        return np.array((qf[0], qf[1], vf[0], vf[1]))
