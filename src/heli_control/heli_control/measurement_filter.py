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
    """The two stages of the module docstring on ``y = [theta, phi, theta_dot, phi_dot]``: the rule is
    heli_control.loop_kernel.filter_step (compiled, the one home), the state a vector of FILTER_FIELDS."""

    def __init__(self):
        from .loop_kernel import FILTER_FIELDS, filter_step

        self.state = np.zeros(len(FILTER_FIELDS))
        self._step = filter_step

    def reset(self) -> None:
        self.state[:] = 0.0

    def __call__(self, y: np.ndarray, dt: float, angle_bandwidth: float, velocity_tau: float,
                 accel: tuple[float, float] | None = None) -> np.ndarray:
        out = np.empty(4)
        a0, a1 = accel if accel is not None else (0.0, 0.0)
        on = self._step(np.asarray(y, dtype=np.float64), float(dt), float(angle_bandwidth), float(velocity_tau),
                        accel is not None, float(a0), float(a1), self.state, out)
        return out if on else y
