"""Integral reinforcement learning control (IRLC), Sections II-E to II-G.

One class implements the paper's controller and, by switching parts off, the
ANNC and RLC baselines (docs/algorithm.md, "Baselines"):

* critic NN (15)-(25) with the threshold cost (16)/(18),
* IBLF virtual control and barrier term (26)-(33),
* action NN (36), (40), (41), control law (37), adaptive laws (38), (39),
* an input limit with anti-windup (docs/algorithm.md, "Input limit and anti-windup").

Every number the paper leaves open is a named field of :class:`IRLCParams`.  This module holds
the parameters and the state; the step itself is ``irlc_kernel.irlc_step`` (compiled, all or nothing;
``loop_kernel.irlc_update`` puts the measurement filter and the nominal model around it).
"""

from __future__ import annotations

import numpy as np

from heli_sim.model import PlantParams

from .irlc_kernel import EST_KAPPA, EST_ZETA, INTERNAL_LABELS, pack  # labels: the step's output layout
# the parameters live in irlc_params (no compiled code); here for the controller's users
from .irlc_params import (ANNC_OVERRIDES, CHOICES, PARAM_DOCS, READ_ONLY, RLC_OVERRIDES,  # noqa: F401
                          ControllerConfigError, IRLCParams, param_range)
from .loop_kernel import irlc_update
from .measurement_filter import MeasurementFilter
from .rbf import grid_centres, grid_table
from .reference import Reference

__all__ = [
    "ControllerConfigError",
    "IRLCParams",
    "IRLCController",
    "INTERNAL_LABELS",
    "ANNC_OVERRIDES",
    "RLC_OVERRIDES",
]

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
        self._grids = (*grid_table(p.critic_counts, p.critic_half_ranges),  # the same, as the kernel walks them
                       *grid_table(p.actor_counts, p.actor_half_ranges))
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
        self._accel = np.zeros(2)  # nominal acceleration under the last command (velocity_model_aid)
        self._yf = np.zeros(4)  # the filtered measurement (scratch)
        # the learned state before the step, restored if the step produced anything non-finite
        self._saved = (self.Wc.copy(), self.Wa.copy(), self._nu_prev.copy(), self._est.copy())  # irlc_step's scratch
        self.nonfinite = 0  # steps refused for a non-finite result (0 V returned, learning undone)

    def learned(self, t: float = float("nan"), source: str = ""):
        """What this controller has learned (heli_control.learned.Learned: weights, estimates, the networks'
        shape), a copy."""
        from .learned import SHAPE_FIELDS, Learned

        return Learned({k: getattr(self.params, k) for k in SHAPE_FIELDS}, self.Wc.copy(), self.Wa.copy(),
                       self.kappa, self.zeta, self.name, t, source)

    def warm_start(self, learned) -> None:
        """Start from ``learned`` (its shape checked against this controller's: ControllerConfigError, one line):
        the weights and estimates replace this controller's, in place (the compiled loop's arrays are these);
        the critic's previous basis is not known, so its first step does not learn (as after a reset)."""
        learned.check(self.params)
        self.reset()
        self.Wc[:, :] = learned.Wc
        self.Wa[:, :] = learned.Wa
        self.kappa, self.zeta = learned.kappa, learned.zeta

    kappa = _estimate(EST_KAPPA, "kappa-hat, its adaptive law (38)")
    zeta = _estimate(EST_ZETA, "zeta-hat, its adaptive law (39)")

    def internals(self) -> np.ndarray:
        """Values named by :data:`INTERNAL_LABELS` after the last update."""
        return self._internals.copy()

    # -- one control step -------------------------------------------------------------
    def update(self, t: float, dt: float, y, ref: Reference) -> np.ndarray:
        """One step of (37) and, if ``dt > 0``, of the learning laws; returns ``u`` (V).

        The maths is :func:`heli_control.loop_kernel.irlc_update` (compiled: the measurement filter, the
        nominal model of heli_sim.plant_kernel, the step of heli_control.irlc_kernel all or nothing).
        """
        u0, u1, ok = irlc_update(np.asarray(y, dtype=np.float64), float(dt), ref.xd, ref.xd_dot, ref.xd_ddot,
                                 *self.kernel_state())
        if not ok:
            self.nonfinite += 1
        return np.array((u0, u1))

    def kernel_state(self) -> tuple:
        """The arguments of heli_control.loop_kernel.irlc_update after the reference: the nominal model, the
        packed parameters, the filter's and the model aid's state, the networks, the learned state, the internals
        (at STATE_INTERNALS), scratch (the arrays are this controller's own: the compiled batch loop updates them in
        place)."""
        g = self._grids
        return (self.plant.packed, self._packed, self._filter.state, self._accel, g[0], g[1], self._inv_w2[0], g[2],
                g[3], self._inv_w2[1], self.Wc, self.Wa, self._nu_prev, self._est, self._nu, self._internals,
                *self._saved, self._yf)
