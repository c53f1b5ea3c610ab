"""Batch closed loop of Section IV and its metrics (no ROS).

Every control period ``T`` (2 ms): the controller reads the state, the
quantizer turns ``u`` into ``H(u)``, and the plant integrates one RK4 step
with ``H(u)`` held (zero-order hold).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from heli_sim.model import VOLTAGE_LIMIT, TruePlant, rk4_step
from heli_sim.presets import make_plant, sensor_model
from heli_sim.sensor import ENCODER_COUNTS, Sensor

from .controllers import internal_labels, make_controller
from .irlc import ControllerConfigError, IRLCParams
from .quantizer import DELTA, MODE, U_MIN, HysteresisQuantizer
from .reference import SineReference

__all__ = ["Scenario", "Trajectory", "run", "LOOPS", "python_only", "open_loop",
           "metrics", "chatter", "metric_windows", "window_tag",
           "window_label", "WINDOW_STARTS", "MIN_WINDOW", "disturbance_bound"]

#: Tracking errors are reported over [a, T] for each start a (T: the run's end), the paper's
#: transient left out ([5, 30] and [10, 30] s for Section IV's 30 s).
WINDOW_STARTS = (5.0, 10.0)
#: A window shorter than this (s) is left out, not computed from a handful of samples.
MIN_WINDOW = 1.0


@dataclass(frozen=True)
class Scenario:
    """What one batch run simulates."""

    case: int = 2
    preset: str = "paper"
    duration: float = 30.0
    period: float = 0.002  # control period T = plant RK4 step
    voltage_limit: float = VOLTAGE_LIMIT
    delta: float = DELTA
    u_min: float = U_MIN
    quantizer_mode: str = MODE
    disturbance_amplitude: float | None = None  # None: the preset's default
    reference: SineReference | None = None  # None: the preset's default (ref())
    sensor: str | None = None  # a key of heli_sim.sensor.SENSORS; None: the preset's (sensor_model())
    # beyond Section IV (heli sweep): c of dL = c L (None: the case's), the disturbance's window, x(0)
    uncertainty: float | None = None
    disturbance_onset: float = 10.0
    disturbance_end: float = math.inf
    x0: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def plant(self) -> TruePlant:
        return make_plant(self.preset, self.case, self.disturbance_amplitude, self.disturbance_onset,
                          self.uncertainty, self.disturbance_end)

    def sensor_model(self):
        """What the controller measures (heli_sim.sensor.sensor_model: by default the preset's)."""
        return sensor_model(self.sensor, self.preset)

    def ref(self) -> SineReference:
        """The reference: Section IV's with the preset's ramp-in (heli_sim.presets: none on the paper preset,
        2 s on aero2, because the real Aero 2 torque constants cannot follow the paper's velocity step at t = 0
        within 24 V without overshooting the constraint; docs/algorithm.md)."""
        if self.reference is not None:
            return self.reference
        from heli_sim.presets import load

        return SineReference(ramp=load(self.preset).reference_ramp)


@dataclass
class Trajectory:
    """Samples of one run; row ``k`` is time ``t[k] = k T`` before the step (``x``: the true state in a
    batch run, the measured one in a bag)."""

    controller: str
    scenario: Scenario
    kc: tuple[float, float]
    t: np.ndarray
    x: np.ndarray  # (n, 4)
    xd: np.ndarray  # (n, 2)
    u: np.ndarray  # (n, 2) controller output
    h: np.ndarray  # (n, 2) quantized, applied
    internals: np.ndarray  # (n, k), columns named by ``labels``
    labels: tuple[str, ...]
    step_ns: np.ndarray | None  # controller wall time per step (None: not measured, the compiled loop)
    quantizer_changes: tuple[int, int]
    params: object = None  # the controller's parameters (IRLCParams or PDParams), when known
    loop: str = ""  # how the batch loop ran: "compiled" or "python (why)" (heli_control.experiment.run)
    wall_s: float = math.nan  # the loop's wall time
    learned: object = None  # what the controller ended with (heli_control.learned.Learned), batch runs of IRLC
    warm_start: str | None = None  # where the controller's learned state came from, if not from zero


#: How :func:`run` steps the loop: ``auto`` (compiled unless the scenario needs Python), ``compiled``, ``python``.
LOOPS = ("auto", "compiled", "python")


def python_only(scenario: Scenario) -> str | None:
    """Why ``scenario`` cannot take the compiled loop (heli_control.batch_kernel), or None."""
    from .reference import SineReference

    if scenario.sensor_model().angle_noise:
        return "the sensor's angle noise draws from numpy's Generator"
    if not isinstance(scenario.ref(), SineReference):
        return f"the reference is a {type(scenario.ref()).__name__}, not a SineReference"
    return None


def run(controller: str, scenario: Scenario = Scenario(), loop: str = "auto", warm_start=None,
        **overrides) -> Trajectory:
    """Run ``controller`` (irlc | annc | rlc | pd) through ``scenario``: by the compiled loop
    (heli_control.batch_kernel) unless ``loop`` is ``python`` or the scenario needs Python (:func:`python_only`;
    ``loop="compiled"`` then refuses); ``Trajectory.loop`` says which ran, and why.  ``warm_start``
    (heli_control.learned.Learned): the IRLC family starts from it; ``Trajectory.learned`` is what it ends with."""
    if loop not in LOOPS:
        raise ValueError(f"loop must be one of {', '.join(LOOPS)}, got {loop!r}")
    why = python_only(scenario)
    if loop == "compiled" and why:
        raise ValueError(f"the compiled loop cannot run this scenario: {why}")
    parts = _parts(controller, scenario, overrides)
    if warm_start is not None:
        if controller == "pd":
            raise ControllerConfigError("warm start: pd learns nothing (irlc, annc and rlc do)")
        parts[1].warm_start(warm_start)
    if loop == "python" or why:
        tr = _run_python(controller, scenario, *parts, why=why or "asked for")
    else:
        tr = _run_compiled(controller, scenario, *parts)
    if controller != "pd":
        tr.learned = parts[1].learned(float(tr.t[-1]), f"batch {controller}")
    tr.warm_start = None if warm_start is None else warm_start.source
    return tr


def _parts(controller: str, scenario: Scenario, overrides: dict):
    """The plant, the controller, the quantizer and the sensor of a run."""
    plant = scenario.plant()
    overrides.setdefault("voltage_limit", scenario.voltage_limit)
    ctrl = make_controller(controller, plant.params, **overrides)
    quant = HysteresisQuantizer(scenario.delta, scenario.u_min, mode=scenario.quantizer_mode,
                                limit=ctrl.params.voltage_limit)
    return plant, ctrl, quant, Sensor(scenario.sensor_model())


def _arrays(ctrl, scenario: Scenario):
    """The trajectory's arrays for ``scenario``: t, x, xd, u, h, internals (zeros)."""
    n = int(round(scenario.duration / scenario.period)) + 1
    t = np.arange(n) * scenario.period
    return t, np.zeros((n, 4)), np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2)), \
        np.zeros((n, len(ctrl.internals())))


def _trajectory(controller, scenario, ctrl, quant, arrays, step_ns, loop: str, wall_s: float) -> Trajectory:
    kc = getattr(ctrl.params, "kc", IRLCParams().kc)  # PD has no constraint: report against the paper's
    return Trajectory(controller, scenario, tuple(kc), *arrays, internal_labels(controller), step_ns,
                      tuple(quant.changes), ctrl.params, loop, wall_s)


def _run_python(controller, scenario, plant, ctrl, quant, sensor, why: str) -> Trajectory:
    """The loop in Python, each part an object (the reference the compiled loop is checked against)."""
    T = scenario.period
    t, x, xd, u, h, internals = arrays = _arrays(ctrl, scenario)
    n = len(t)
    step_ns = np.zeros(n, dtype=np.int64)
    reference = scenario.ref()
    state = np.array(scenario.x0, dtype=float)  # x(0) = 0 in Section IV
    clock = time.perf_counter_ns
    start = time.perf_counter()
    for k in range(n):
        tk = t[k]
        ref = reference(tk)
        t0 = clock()
        uk = ctrl.update(tk, T if k else 0.0, sensor.measure(tk, state), ref)
        step_ns[k] = clock() - t0
        hk = quant(uk)
        x[k], xd[k], u[k], h[k] = state, ref.xd, uk, hk
        internals[k] = ctrl.internals()
        if not math.isfinite(sum(state.tolist())):  # NaN or inf anywhere (cheaper than np.isfinite)
            break
        state = rk4_step(tk, state, hk, T, plant)
    return _trajectory(controller, scenario, ctrl, quant, arrays, step_ns, f"python ({why})",
                       time.perf_counter() - start)


def _run_compiled(controller, scenario, plant, ctrl, quant, sensor) -> Trajectory:
    """heli_control.batch_kernel.closed_loop on the parts' own state (they end the run as the Python loop
    leaves them)."""
    from .batch_kernel import NONFINITE_COMMAND, closed_loop

    t, x, xd, u, h, internals = arrays = _arrays(ctrl, scenario)
    ref = scenario.ref()
    m = sensor.model
    cpr = m.counts_per_rev or (0, 0)
    sens = np.array([float(m.counts_per_rev is not None), float(m.tachometer), cpr[0], cpr[1], m.tach_timeout])
    pd = controller == "pd"
    if pd:
        p = ctrl.params
        gains, vlim, irlc = p.packed(), float(p.voltage_limit), \
            _irlc_placeholder(plant.params.packed, internals.shape[1])
    else:
        gains, vlim, irlc = np.zeros(7), 0.0, ctrl.kernel_state()
    start = time.perf_counter()
    steps, status, nonfinite = closed_loop(
        scenario.period, np.array(scenario.x0, dtype=np.float64),
        np.array((ref.amplitude[0], ref.amplitude[1], ref.frequency, ref.ramp), dtype=np.float64), plant.packed,
        sens, m.delay_steps, sensor.tachometers[0].state, sensor.tachometers[1].state, *quant.kernel_state(),
        pd, gains, vlim, irlc, x, xd, u, h, internals, np.zeros((len(t), 4)))
    wall = time.perf_counter() - start
    if status >= NONFINITE_COMMAND:  # what the Python loop's quantizer raises
        ch = status - NONFINITE_COMMAND
        raise ValueError(f"quantizer input on channel {ch} is not finite: {float(u[steps, ch])!r}")
    if not pd:
        ctrl.nonfinite += nonfinite
    return _trajectory(controller, scenario, ctrl, quant, arrays, None, "compiled", wall)


def _irlc_placeholder(packed_nominal: np.ndarray, n_internals: int) -> tuple:
    """IRLCController.kernel_state()'s types for a PD run (one compiled closed_loop for every controller): the
    nominal model first, the internals at loop_kernel.STATE_INTERNALS, the rest unused."""
    z, n = np.zeros, np.zeros(1, dtype=np.int64)
    return (packed_nominal, z(1), z(1), z(2), z((1, 1)), n, 1.0, z((1, 1)), n, 1.0, z((1, 2)), z((1, 2)), z(1), z(3),
            z(2), z(n_internals), z((1, 2)), z((1, 2)), z(1), z(3), z(4))


def open_loop(ctrl, t: np.ndarray, x: np.ndarray, reference) -> np.ndarray:
    """The commands ``ctrl`` gives for recorded states ``x`` at times ``t`` (an offline what-if: the
    plant does not react).  ``dt`` is the measured spacing, as in the controller node."""
    u = np.zeros((len(t), 2))
    for k in range(len(t)):
        u[k] = ctrl.update(t[k], t[k] - t[k - 1] if k else 0.0, x[k], reference(t[k]))
    return u


def metric_windows(end: float, windows=None) -> list[tuple[float, float]]:
    """The windows of a run ending at ``end`` s: ``windows`` ((a, b) pairs; b = None: the end), by default
    [a, end] for each of :data:`WINDOW_STARTS` (the whole run if it is too short for them); each
    clipped to the run, those shorter than :data:`MIN_WINDOW` left out."""
    pairs = windows if windows is not None else [(a, None) for a in WINDOW_STARTS]
    out = []
    for a, b in pairs:
        b = end if b is None else min(b, end)
        a = max(a, 0.0)
        if b - a >= MIN_WINDOW - 1e-9 and (a, b) not in out:
            out.append((a, b))
    if not out and windows is None and end >= MIN_WINDOW - 1e-9:
        out.append((0.0, end))  # a run too short for the default windows: the whole run
    return out


def window_label(a: float, b: float) -> str:
    """A window as a person reads it: ``[5, 10] s`` (ends to 10 ms: a run's last step is at 29.998 s)."""
    return f"[{round(a, 2):g}, {round(b, 2):g}] s"


def window_tag(a: float, b: float) -> str:
    """A window in metric keys: ``5_30`` for [5, 30] s (``12.5`` as ``12p5``)."""
    return f"{a:g}_{b:g}".replace(".", "p")


def metrics(tr: Trajectory, kc: tuple[float, float] | None = None, windows=None) -> dict:
    """The batch metrics of one run (see docs/batch-and-sweeps.md, "Batch reproduction"); ``windows`` as for
    :func:`metric_windows`.  ``steps`` and ``steps_<window>`` say over how many samples each is taken."""
    kc = np.asarray(kc if kc is not None else tr.kc)
    z1 = tr.x[:, :2] - tr.xd
    end = float(tr.t[-1]) if len(tr.t) else 0.0
    wins = metric_windows(end, windows)
    out: dict = {"controller": tr.controller, "steps": int(len(tr.t)), "windows": [[a, b] for a, b in wins]}
    for a, b in wins:
        w = (tr.t >= a - 1e-9) & (tr.t <= b + 1e-9)
        tag = window_tag(a, b)
        out[f"steps_{tag}"] = int(np.count_nonzero(w))
        for i, axis in enumerate(("pitch", "yaw")):
            e = z1[w, i]
            out[f"rms_z1_{axis}_{tag}"] = float(np.sqrt(np.mean(e**2))) if e.size else math.nan
            out[f"max_z1_{axis}_{tag}"] = float(np.max(np.abs(e))) if e.size else math.nan
    margin = kc - np.abs(tr.x[:, :2])
    out["constraint_held"] = bool(np.all(margin > 0.0) and np.all(np.isfinite(tr.x)))
    out["min_margin_pitch"] = float(np.min(margin[:, 0]))
    out["min_margin_yaw"] = float(np.min(margin[:, 1]))
    out["max_abs_u"] = float(np.max(np.abs(tr.u)))
    out["max_abs_h"] = float(np.max(np.abs(tr.h)))
    duration = max(tr.t[-1] - tr.t[0], tr.scenario.period)
    out["quantizer_changes_per_s_pitch"] = tr.quantizer_changes[0] / duration
    out["quantizer_changes_per_s_yaw"] = tr.quantizer_changes[1] / duration
    out["saturated_fraction"] = float(np.mean(tr.internals[:, tr.labels.index("saturated")]))
    out.update(chatter(tr.u, tr.x))
    out["controller_us_median"] = float(np.median(tr.step_ns[1:]) / 1000.0) if tr.step_ns is not None else math.nan
    out["loop_us_per_step"] = 1e6 * tr.wall_s / len(tr.t) if len(tr.t) else math.nan
    out["finite"] = bool(np.all(np.isfinite(tr.x)) and math.isfinite(out["max_abs_u"]))
    return out


def chatter(u: np.ndarray, x: np.ndarray) -> dict:
    """How much the command moves: median and p95 of ``|u[k] - u[k-1]|`` per axis (V per step), and the
    median of ``|du| / counts`` over the steps where the angle crossed an Aero 2 encoder count (2880 /
    4096 per revolution; V per count: how much one count of the encoder turns into volts)."""
    out = {}
    du = np.abs(np.diff(u, axis=0))
    for i, axis in enumerate(("pitch", "yaw")):
        d = du[:, i] if du.size else np.zeros(0)
        out[f"du_median_{axis}"] = float(np.median(d)) if d.size else math.nan
        out[f"du_p95_{axis}"] = float(np.percentile(d, 95)) if d.size else math.nan
        counts = np.floor(x[:, i] * ENCODER_COUNTS[i] / (2 * math.pi) + 1e-6)  # a measured angle is a count
        moved = np.abs(np.diff(counts))
        step = moved > 0
        out[f"du_per_count_{axis}"] = float(np.median(d[step] / moved[step])) if np.any(step) else math.nan
    return out


def disturbance_bound(preset: str = "paper", uncertainty: float = -0.6, limit: float = VOLTAGE_LIMIT,
                      onset: float = 10.0, duration: float = 30.0, reference=None, dt: float = 0.002) -> float:
    """The largest disturbance amplitude D (rad/s^2) of (49)'s shape that ``±limit`` V can cancel along the
    reference: with the state on x_d, the input the true plant (4) needs is
    ``u(t) = B(x_d)^-1 (x_d'' - (1+c) L(x_d) - D s(t))``, ``s = [sin t, cos t]`` after the onset; each axis
    ``|a_i(t) - D b_i(t)| <= limit`` for all t bounds D.  Computed on a time grid, not swept."""
    from heli_sim.model import nominal_terms
    from heli_sim.presets import plant_params

    from .reference import SineReference

    ref = reference or SineReference()
    p = plant_params(preset)
    lo, hi = 0.0, math.inf
    for t in np.arange(onset + dt, duration + 1e-9, dt):
        r = ref(t)
        x = np.array([r.xd[0], r.xd[1], r.xd_dot[0], r.xd_dot[1]])
        L, B = nominal_terms(x, p)
        binv = np.linalg.inv(B)
        a = binv @ (r.xd_ddot - (1.0 + uncertainty) * L)
        b = binv @ np.array([math.sin(t), math.cos(t)])
        for i in range(2):
            if abs(a[i]) > limit:
                return 0.0  # even without a disturbance the reference needs more than the limit
            if b[i] > 1e-12:
                hi = min(hi, (a[i] + limit) / b[i])
                lo = max(lo, (a[i] - limit) / b[i])
            elif b[i] < -1e-12:
                hi = min(hi, (a[i] - limit) / b[i])
                lo = max(lo, (a[i] + limit) / b[i])
    return float(hi) if lo <= 0.0 <= hi else 0.0
