"""The IRLC update alone in a compiled loop, for ``heli bench`` (heli_bringup.bench.batch): what the batch loop's
step costs beyond the controller is the rest (sensor, quantizer, plant, bookkeeping)."""

from __future__ import annotations

from numba import njit

from heli_control.loop_kernel import irlc_update

__all__ = ["replay"]


@njit(cache=True)
def replay(Y, R, T, state):
    """heli_control.loop_kernel.irlc_update on each measurement ``Y[k]`` with the reference ``R[k]`` (x_d, its
    two derivatives), ``dt = T`` from the second; ``state``: IRLCController.kernel_state()."""
    for k in range(Y.shape[0]):
        irlc_update(Y[k], T if k else 0.0, R[k, 0:2], R[k, 2:4], R[k, 4:6], *state)
