"""What the Aero 2's sensors report of the plant's state, free of ROS: the one home of the encoder
resolution and the software tachometer, used by ``batch --sensor``, and by the emulated board.

Encoders (Aero 2 user manual p.7; quadrature 4X): the board's counter reads
``count = floor(angle * cpr / 2 pi)`` from the position at zeroing, with ``cpr`` = 2880 (pitch) and
4096 (yaw) counts per revolution, so the measured angle ``count * 2 pi / cpr`` moves in steps of
2.18 / 1.53 mrad.

Software tachometer (board channels 14002 / 14003, counts/s; the manual says only that velocity "is
measured using the included software tachometers").  Modelled as the usual period-measuring
tachometer -- an assumption, written down in docs/algorithm.md, "Sensing": the board times the
encoder's edges; the rate is one count over the time between the last two edges of the same
direction (the edges' times interpolated within the sample, as a board clock far faster than the
loop would have them), never more than one count over the time since the last edge (so it decays
once the edges stop), and 0 after ``tach_timeout`` without an edge or on a reversal.  At speed it is
close to the true rate; at low speed it is quantized (a count per sample period is 1.09 rad/s on
pitch at 2 ms) and it lags.

Optional: white noise on the angle before the counter (vibration; ``angle_noise`` rad) and a delay of
whole samples (``delay_steps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ENCODER_COUNTS", "SensorModel", "SENSORS", "Sensor", "Tachometer", "encoder_counts"]

#: Counts per revolution of the Aero 2's pitch and yaw encoders (UM p.7: 720 and 1024 lines, 4X).
ENCODER_COUNTS = (2880, 4096)


def encoder_counts(angle: float, cpr: int) -> int:
    """The counter's reading for ``angle`` (rad from the zero)."""
    return math.floor(angle * cpr / (2.0 * math.pi))


@dataclass(frozen=True)
class SensorModel:
    """How the plant's state is measured."""

    name: str
    counts_per_rev: tuple[int, int] | None = None  # pitch, yaw; None: exact angles
    tachometer: bool = False  # velocity from the software tachometer (else exact)
    tach_timeout: float = 0.05  # s without an edge -> 0
    angle_noise: float = 0.0  # rad, std of white noise on the angle before the counter
    delay_steps: int = 0  # whole samples between the plant and the measurement


#: ``ideal``: the exact state (the paper's assumption); ``aero2``: the rig's encoders and tachometer.
SENSORS: dict[str, SensorModel] = {
    "ideal": SensorModel("ideal"),
    "aero2": SensorModel("aero2", counts_per_rev=ENCODER_COUNTS, tachometer=True),
}


class Tachometer:
    """The period-measuring tachometer of one encoder (module docstring), in counts/s: its rule is
    heli_sim.plant_kernel.tach_update (compiled, the one home), its state a row of TACH_FIELDS."""

    def __init__(self, timeout: float = 0.05):
        from .plant_kernel import TACH_FIELDS, tach_update  # numba, on first use (the module's importers need not)

        self.timeout = timeout
        self.state = np.zeros(len(TACH_FIELDS))
        self.state[TACH_FIELDS.index("interval")] = math.inf  # time between the last two edges of one direction
        self._update = tach_update

    def update(self, t: float, counts_angle: float) -> float:
        """The rate at time ``t`` for the angle ``counts_angle`` (in counts, not floored)."""
        return self._update(t, counts_angle, self.timeout, self.state)


class Sensor:
    """The measurement of a plant's state under a :class:`SensorModel` (stateful: the tachometer's
    edges and the delay line); ``seed`` fixes the noise."""

    def __init__(self, model: SensorModel, seed: int = 0):
        self.model = model
        self._rng = np.random.default_rng(seed)
        self.tachometers = [Tachometer(model.tach_timeout), Tachometer(model.tach_timeout)]
        self._queue: list[np.ndarray] = []

    def read(self, t: float, x) -> tuple[list[int], list[float]]:
        """The board's view of ``x`` at time ``t``: encoder counts and tachometer rates (counts/s) of
        pitch and yaw (needs ``counts_per_rev``)."""
        cpr = self.model.counts_per_rev
        counts, rates = [], []
        for i in range(2):
            a = float(x[i]) + (self._rng.normal(0.0, self.model.angle_noise) if self.model.angle_noise else 0.0)
            ac = a * cpr[i] / (2.0 * math.pi)
            counts.append(math.floor(ac))
            ideal = float(x[2 + i]) * cpr[i] / (2 * math.pi)
            rates.append(self.tachometers[i].update(t, ac) if self.model.tachometer else ideal)
        return counts, rates

    def measure(self, t: float, x) -> np.ndarray:
        """The state ``[theta, phi, theta_dot, phi_dot]`` as measured at time ``t``."""
        m = self.model
        if m.counts_per_rev is None:
            y = np.array(x, dtype=float)
            if m.angle_noise:
                y[:2] += self._rng.normal(0.0, m.angle_noise, 2)
        else:
            counts, rates = self.read(t, x)
            q = [2.0 * math.pi / c for c in m.counts_per_rev]
            vel = [rates[i] * q[i] for i in range(2)] if m.tachometer else [float(x[2]), float(x[3])]
            y = np.array([counts[0] * q[0], counts[1] * q[1], vel[0], vel[1]])
        if m.delay_steps <= 0:
            return y
        self._queue.append(y)
        if len(self._queue) <= m.delay_steps:
            return self._queue[0].copy()  # the first measurement until the line fills
        return self._queue.pop(0)
