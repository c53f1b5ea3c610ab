"""The batch rows of ``heli bench`` (no ROS): a 30 s batch run, the loop's step against the IRLC step alone, and
the sweep's throughput, each repeated for its spread (issue 31)."""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

__all__ = ["batch_rows", "spread"]

#: How often the batch figures are taken (their spread is the host's, not the code's).
REPEATS = 5


def spread(values: list[float]) -> dict:
    """median, min and max of ``values``, and the values."""
    return {"median": statistics.median(values), "min": min(values), "max": max(values), "runs": list(values)}


def _step_alone(repeats: int) -> list[float]:
    """us per step of the IRLC update alone (heli_control.loop_kernel.irlc_update, compiled, called from a compiled
    loop) on the measurements and references of a 30 s batch run: what the loop costs beyond it is the rest."""
    import numpy as np

    from heli_control.controllers import make_controller
    from heli_control.experiment import Scenario, run

    from .replay_kernel import replay

    sc = Scenario(duration=30.0)
    tr = run("irlc", sc)
    ref = sc.ref()
    R = np.array([np.concatenate([(r := ref(t)).xd, r.xd_dot, r.xd_ddot]) for t in tr.t])
    Y = np.ascontiguousarray(tr.x)  # the ideal sensor: the measurement is the state
    out = []
    for i in range(repeats + 1):
        ctrl = make_controller("irlc", sc.plant().params, voltage_limit=sc.voltage_limit)
        t0 = time.perf_counter()
        replay(Y, R, sc.period, ctrl.kernel_state())
        if i:  # the first call compiles
            out.append(1e6 * (time.perf_counter() - t0) / len(Y))
    return out


def _sweep(quick: bool) -> dict:
    """The robustness study (heli_bringup.sweep.STUDIES) on the local pool with the default workers, timed from
    the call to the last row (the pool's start included); quick: 3 of its 13 uncertainties (120 of the 520 runs,
    the same mix of controllers and disturbances), the study's time projected from the rate."""
    from dataclasses import replace

    from .. import sweep as sw

    study = sw.STUDIES["robustness"]
    jobs = sw.jobs_of(study)
    if quick:
        c = study.axes[0]
        study = replace(study, axes=(replace(c, values=(c.values[0], c.values[6], c.values[-1])), *study.axes[1:]))
    with tempfile.TemporaryDirectory(prefix="heli-bench-sweep-") as tmp:
        t0 = time.perf_counter()
        rows = sw.run_sweep(study, Path(tmp), progress=False)
        wall = time.perf_counter() - t0
    failed = sum(1 for r in rows if "error" in r)
    return {"jobs": len(rows), "failed": failed, "wall_s": wall, "runs_per_s": len(rows) / wall,
            "study_jobs": len(jobs), "study_s": len(jobs) * wall / len(rows), "projected": quick}


def batch_rows(quick: bool = False) -> dict:
    """``batch_30s_s`` (the compiled loop, irlc), ``loop_step_us`` (the whole compiled loop per step) against
    ``irlc_step_us`` (the IRLC update alone) and the Python loop's ``python_loop_step_us``, and ``sweep``."""
    from heli_control.experiment import Scenario, run

    run("irlc", Scenario(duration=0.01))  # the loop's numba cache loaded
    batch, loop, python = [], [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        tr = run("irlc", Scenario(duration=30.0))
        batch.append(time.perf_counter() - t0)
        loop.append(1e6 * tr.wall_s / len(tr.t))
    for _ in range(2 if quick else 3):
        tr = run("irlc", Scenario(duration=10.0), loop="python")
        python.append(1e6 * tr.wall_s / len(tr.t))
    return {"batch_30s_s": spread(batch), "loop_step_us": spread(loop), "irlc_step_us": spread(_step_alone(REPEATS)),
            "python_loop_step_us": spread(python), "sweep": _sweep(quick)}
