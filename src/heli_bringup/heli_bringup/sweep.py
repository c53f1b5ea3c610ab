"""``heli sweep``: controllers × scenarios through the batch loop, in parallel, resumable (no ROS).

A sweep is a list of **axes** (a scenario value or an IRLC-family parameter, each with its values) and a
list of controllers; the jobs are every combination (a grid) and/or ``samples`` random draws of the
range axes (uniform, ``seed``).  Each job is one :func:`heli_control.experiment.run` and its metrics.

- Axis values: ``a:b:n`` (n points from a to b), ``a:b`` (a range: drawn when sampling), ``v1,v2,...`` or a
  YAML list ``[[0, 0], [0.25, 0.2]]`` (for the pair-valued ``x0``); checked before any job starts against
  :data:`SCENARIO_SPECS` or the controller node's parameter specs (the names and ranges of
  ``ros2 param set``), naming the axis and its range.
- Every finished job is appended at once to ``results.jsonl`` in the output directory (flushed and
  synced): a sweep stopped any way loses no finished job, and the same command skips the jobs there
  (by key: the job's values and controller).  A job that raises is recorded with its error.
- Runs on a local process pool (all cores) or, with ``scheduler``, on a Dask distributed cluster.
- Then ``results.csv`` / ``results.json`` (a row per job: every value, the controller, every batch metric
  but the wall-clock step time, and the derived ``rms_z1`` and ``min_margin``), a summary per controller
  and the figures (heli_control.figures: heat maps over two axes, a box plot).
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np
import yaml

from heli_control.controllers import CONTROLLERS
from heli_control.experiment import Scenario
from heli_control.quantizer import DELTA, U_MIN
from heli_msgs_py.interface import NODE_NAMES
from heli_nodekit.params import ParamSpec
from heli_sim.model import VOLTAGE_LIMIT
from heli_sim.presets import why_not

from .tables import TIMINGS

__all__ = ["SCENARIO_SPECS", "Axis", "Sweep", "parse_axis", "jobs_of", "run_job", "run_sweep", "summary",
           "STUDIES", "JOURNAL", "read_journal"]

JOURNAL = "results.jsonl"

#: The scenario values a sweep can vary (heli_control.experiment.Scenario fields, or parts of them).
SCENARIO_SPECS = {s.name: s for s in (
    ParamSpec("uncertainty", 0.0, "c in dL = c L of (4) (None: the case's)", lo=-0.95, hi=2.0),
    ParamSpec("disturbance_amplitude", 2.0, "disturbance (49) amplitude, rad/s^2", lo=0.0, hi=100.0),
    ParamSpec("disturbance_onset", 10.0, "disturbance onset, s", lo=0.0, hi=1e4),
    ParamSpec("disturbance_end", math.inf, "disturbance end, s (inf: never)", lo=0.0, hi=math.inf),
    ParamSpec("reference_amplitude", (math.pi / 9.0, math.pi / 12.0), "x_d amplitudes [pitch, yaw], rad", lo=0.0,
              hi=1.5, length=2),
    ParamSpec("reference_frequency", 1.0, "x_d frequency, rad/s", lo=1e-3, hi=50.0),
    ParamSpec("x0", (0.0, 0.0), "initial angles [pitch, yaw], rad (inside the constraint set; rates 0)", lo=-1.5,
              hi=1.5, length=2),
    ParamSpec("delta", DELTA, "quantizer delta of (6)", lo=1e-6, hi=0.999),
    ParamSpec("u_min", U_MIN, "quantizer dead zone u_min of (6), V", lo=1e-6, hi=100.0),
    ParamSpec("voltage_limit", VOLTAGE_LIMIT, "V before the quantizer", lo=1e-3, hi=math.inf),
    ParamSpec("preset", "paper", "plant parameters: paper, aero2 or a preset file (heli_sim.presets)",
              validate=why_not),
    ParamSpec("case", 2, "Section IV case (its uncertainty unless 'uncertainty' is swept)", choices=(1, 2)),
    ParamSpec("duration", Scenario().duration, "plant seconds", lo=1.0, hi=600.0),
)}


@dataclass(frozen=True)
class Axis:
    name: str
    values: tuple = ()  # grid or list values
    span: tuple[float, float] | None = None  # a range, drawn when sampling

    @property
    def controller(self) -> bool:
        return self.name not in SCENARIO_SPECS


def _controller_specs() -> dict[str, ParamSpec]:
    from heli_control.controller_params import controller_specs
    from heli_control.irlc_params import IRLCParams

    names = {f.name for f in fields(IRLCParams)}
    return {s.name: s for s in controller_specs() if s.name in names}


def _spec(name: str) -> ParamSpec:
    if name in SCENARIO_SPECS:
        return SCENARIO_SPECS[name]
    specs = _controller_specs()
    if name not in specs:
        raise ValueError(f"sweep: no scenario value or IRLC parameter {name!r} (scenario: "
                         f"{', '.join(SCENARIO_SPECS)}; or a heli_controller parameter, e.g. k1, lambda_a)")
    return specs[name]


def _checked(spec: ParamSpec, value, axis: str):
    """``value`` as the spec's type, checked, or ValueError naming the axis."""
    try:
        v = spec.check(spec.coerce(value))
    except ValueError as e:
        hint = ""
        if isinstance(spec.default, tuple) and not isinstance(value, (list, tuple)):  # k1=5,10: one list per point
            d = list(spec.default)
            hint = (f" (each point of a list parameter is a list: {axis}=[{d},{[2 * v for v in d]}], "
                    f"quoted for the shell)")
        raise ValueError(f"sweep: axis {axis}: {e}{hint}") from None
    return tuple(v) if isinstance(v, list) else v


def parse_axis(text: str) -> Axis:
    """``name=a:b:n`` | ``name=a:b`` | ``name=v1,v2,...`` | ``name=[...]`` -> a checked :class:`Axis`."""
    name, sep, rhs = text.partition("=")
    name, rhs = name.strip(), rhs.strip()
    name = name.removeprefix(f"{NODE_NAMES['controller']}.")  # run/batch --set's spelling: heli_controller.k1
    if not sep or not name or not rhs:
        raise ValueError(f"sweep: an axis is name=values (a:b:n, a:b, v1,v2,... or a YAML list), got {text!r}")
    spec = _spec(name)
    parts = rhs.split(":")
    if len(parts) in (2, 3) and not rhs.startswith("["):
        try:
            a, b = float(parts[0]), float(parts[1])
        except ValueError:
            raise ValueError(f"sweep: axis {name}: {rhs!r} is not a:b:n or a:b with numbers") from None
        for v in (a, b):
            _checked(spec, v, name)
        if len(parts) == 2:
            return Axis(name, span=(a, b))
        try:
            n = int(parts[2])
        except ValueError:
            raise ValueError(f"sweep: axis {name}: the number of points in {rhs!r} is not an integer") from None
        if n < 1:
            raise ValueError(f"sweep: axis {name}: at least one point, got {n}")
        values = [round(float(v), 12) for v in np.linspace(a, b, n)]
    else:
        loaded = yaml.safe_load(rhs if rhs.startswith("[") else f"[{rhs}]")
        values = loaded if isinstance(loaded, list) else [loaded]
    if not values:
        raise ValueError(f"sweep: axis {name}: no values")
    return Axis(name, tuple(_checked(spec, v, name) for v in values))


@dataclass(frozen=True)
class Sweep:
    axes: tuple[Axis, ...]
    controllers: tuple[str, ...] = tuple(CONTROLLERS)
    samples: int = 0
    seed: int = 0
    fixed: dict = field(default_factory=dict)  # scenario values every job has (e.g. duration)


def _job_key(controller: str, values: dict) -> str:
    text = json.dumps({"controller": controller, **values}, sort_keys=True, default=list)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def jobs_of(sweep: Sweep) -> list[dict]:
    """Every job: ``{"key", "controller", "values"}``.  PD has no IRLC parameters: its jobs leave those axes
    out (one PD job per scenario, not one per gain)."""
    for c in sweep.controllers:
        if c not in CONTROLLERS:
            raise ValueError(f"sweep: unknown controller {c!r} (known: {', '.join(CONTROLLERS)})")
    grid = [a for a in sweep.axes if a.span is None]
    ranged = [a for a in sweep.axes if a.span is not None]
    if ranged and sweep.samples <= 0:
        raise ValueError(f"sweep: axes {[a.name for a in ranged]} are ranges (a:b): give samples to draw, or a:b:n")
    draws = [{}]
    if ranged:
        rng = np.random.default_rng(sweep.seed)
        draws = [{a.name: round(float(rng.uniform(*a.span)), 12) for a in ranged} for _ in range(sweep.samples)]
    jobs, seen = [], set()
    for combo in itertools.product(*[a.values for a in grid]):
        for draw in draws:
            base = {**sweep.fixed, **dict(zip([a.name for a in grid], combo)), **draw}
            for c in sweep.controllers:
                values = {k: v for k, v in base.items() if c != "pd" or k in SCENARIO_SPECS}
                values = {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}
                key = _job_key(c, values)
                if key not in seen:
                    seen.add(key)
                    jobs.append({"key": key, "controller": c, "values": values})
    for job in jobs:
        _scenario(job["values"])  # refuse a bad combination (x0 outside Kc) before anything runs
    return jobs


def _scenario(values: dict):
    from heli_control.irlc import IRLCParams
    from heli_control.reference import SineReference

    sc = Scenario()
    kw = {}
    for name in ("uncertainty", "disturbance_amplitude", "disturbance_onset", "disturbance_end", "delta", "u_min",
                 "voltage_limit", "preset", "case", "duration"):
        if name in values:
            kw[name] = values[name]
    sc = replace(sc, **kw)
    if "reference_amplitude" in values or "reference_frequency" in values:
        ref = sc.ref()
        sc = replace(sc, reference=SineReference(amplitude=tuple(values.get("reference_amplitude", ref.amplitude)),
                                                 frequency=values.get("reference_frequency", ref.frequency),
                                                 ramp=ref.ramp))
    if "x0" in values:
        kc = tuple(values.get("kc", IRLCParams().kc))
        x0 = tuple(float(v) for v in values["x0"])
        if any(abs(x0[i]) >= kc[i] for i in range(2)):
            raise ValueError(f"sweep: x0 {list(x0)} is outside the constraint set |x1| < Kc = {list(kc)}")
        sc = replace(sc, x0=(x0[0], x0[1], 0.0, 0.0))
    return sc


def run_job(job: dict) -> dict:
    """One job through the batch loop -> its row (module level: the pool and Dask pickle it by name)."""
    from heli_control.experiment import metrics, run

    row = {"key": job["key"], "controller": job["controller"], **job["values"]}
    try:
        values = job["values"]
        sc = _scenario(values)
        overrides = {k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items() if k not in SCENARIO_SPECS}
        tr = run(job["controller"], sc, **overrides)
        m = metrics(tr)
        for k in TIMINGS:  # wall-clock figures are the bench's, not a sweep's (they differ run to run)
            m.pop(k, None)
        m.pop("controller", None)
        m.pop("windows", None)
        row.update(m)
        row.update(_envelope(tr))
    except Exception as e:  # noqa: BLE001 -- a failing job is recorded with its error; the sweep goes on
        row["error"] = f"{type(e).__name__}: {e}"
    return row


def _envelope(tr) -> dict:
    """What the row says about the constraint beyond the batch metrics: the combined RMS |z1| over the last
    window, the smallest margin, and if broken: when first, by how much at most, and inside again at the end."""
    kc = np.asarray(tr.kc)
    z1 = tr.x[:, :2] - tr.xd
    end = tr.t[-1]
    w = tr.t >= min(10.0, end / 2.0) - 1e-9
    excess = np.abs(tr.x[:, :2]) - kc
    broken = np.any(excess >= 0.0, axis=1) | ~np.all(np.isfinite(tr.x), axis=1)
    tail = tr.t >= end - 2.0
    out = {"rms_z1": float(np.sqrt(np.mean(np.sum(z1[w] ** 2, axis=1)))) if np.any(w) else math.nan,
           "min_margin": float(np.nanmin(-excess)) if np.all(np.isfinite(tr.x)) else -math.inf,
           "first_violation_s": float(tr.t[np.argmax(broken)]) if np.any(broken) else None,
           "max_excess_rad": float(np.nanmax(excess)) if np.any(broken) and np.all(np.isfinite(tr.x)) else None,
           "inside_at_end": bool(not np.any(broken[tail]))}
    return out


def read_journal(path: Path) -> dict[str, dict]:
    """The finished jobs in a journal, by key (a line cut short by a kill is not one)."""
    done = {}
    if not path.is_file():
        return done
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a line cut short by a kill: that job runs again
        if isinstance(row, dict) and "key" in row:
            done[row["key"]] = row
    return done


class _Progress:
    def __init__(self, total: int, done: int, stream=sys.stderr):
        self.total, self.done, self.failed = total, done, 0
        self._start_done, self._t0, self._stream = done, time.monotonic(), stream

    def step(self, row: dict) -> None:
        self.done += 1
        self.failed += "error" in row
        ran = self.done - self._start_done
        el = time.monotonic() - self._t0
        left = el / ran * (self.total - self.done) if ran else math.nan
        width = 30
        bar = "#" * int(width * self.done / max(self.total, 1))
        self._stream.write(f"\rsweep [{bar:<{width}s}] {self.done}/{self.total} done"
                           f"{f', {self.failed} failed' if self.failed else ''}, {el:.0f} s, ~{left:.0f} s left ")
        self._stream.flush()

    def close(self) -> None:
        self._stream.write("\n")
        self._stream.flush()


def run_sweep(sweep: Sweep, out: Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> list[dict]:
    """Run the jobs not yet in ``out/results.jsonl``; returns every row (finished before or now), in job order."""
    jobs = jobs_of(sweep)
    out.mkdir(parents=True, exist_ok=True)
    journal = out / JOURNAL
    done = read_journal(journal)
    todo = [j for j in jobs if j["key"] not in done]
    bar = _Progress(len(jobs), len(jobs) - len(todo)) if progress else None
    if journal.is_file() and journal.stat().st_size and not journal.read_bytes().endswith(b"\n"):
        with open(journal, "a") as f:
            f.write("\n")  # a line cut short by a kill stays alone (and is read as not done)
    with open(journal, "a") as f:
        def record(row: dict) -> None:
            f.write(json.dumps(row, default=_json_default) + "\n")
            f.flush()
            os.fsync(f.fileno())
            done[row["key"]] = row
            if bar is not None:
                bar.step(row)

        try:
            if scheduler:
                _on_dask(todo, scheduler, record)
            else:
                _on_pool(todo, workers or os.cpu_count() or 1, record)
        finally:
            if bar is not None:
                bar.close()
    return [done[j["key"]] for j in jobs if j["key"] in done]


def _on_pool(todo: list[dict], workers: int, record) -> None:
    from concurrent.futures import ProcessPoolExecutor, as_completed

    if not todo:
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), initializer=_worker_start)
    try:
        futures = [pool.submit(run_job, j) for j in todo]
        for fut in as_completed(futures):
            record(fut.result())
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def _worker_start() -> None:
    """A pool worker dies with the sweep (a killed sweep leaves no worker behind) and leaves Ctrl-C to it."""
    import signal

    from .procs import die_with_parent

    die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _on_dask(todo: list[dict], scheduler: str, record) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RuntimeError("--scheduler needs Dask's distributed package: pip install distributed") from None
    with Client(scheduler) as client:
        futures = client.map(run_job, todo, pure=False)
        for fut in as_completed(futures):
            record(fut.result())


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, tuple):
        return list(v)
    raise TypeError(f"not JSON: {type(v).__name__}")


def summary(rows: list[dict]) -> list[dict]:
    """Per controller: jobs, failed, constraint held, median and worst RMS |z1| and smallest margin."""
    out = []
    for c in dict.fromkeys(r["controller"] for r in rows):
        ok = [r for r in rows if r["controller"] == c and "error" not in r]
        rms = np.array([r["rms_z1"] for r in ok], dtype=float)
        margin = np.array([r["min_margin"] for r in ok], dtype=float)
        out.append({"controller": c, "jobs": sum(r["controller"] == c for r in rows),
                    "failed": sum(r["controller"] == c and "error" in r for r in rows),
                    "held": sum(bool(r.get("constraint_held")) for r in ok),
                    "rms_z1_median": float(np.nanmedian(rms)) if rms.size else math.nan,
                    "rms_z1_worst": float(np.nanmax(rms)) if rms.size else math.nan,
                    "margin_median": float(np.median(margin)) if margin.size else math.nan,
                    "margin_worst": float(np.min(margin)) if margin.size else math.nan})
    return out


def format_summary(rows: list[dict]) -> str:
    lines = [f"{'controller':10s} {'jobs':>5s} {'failed':>6s} {'held':>5s} {'RMS|z1| med':>12s} {'worst':>10s} "
             f"{'margin med':>11s} {'worst':>10s}"]
    for s in summary(rows):
        lines.append(f"{s['controller']:10s} {s['jobs']:5d} {s['failed']:6d} {s['held']:5d} "
                     f"{s['rms_z1_median']:12.5f} {s['rms_z1_worst']:10.5f} {s['margin_median']:11.4f} "
                     f"{s['margin_worst']:10.4f}")
    return "\n".join(lines)


def write_results(rows: list[dict], out: Path) -> list[Path]:
    """``results.json`` and ``results.csv`` (one row per job, the union of the columns)."""
    (out / "results.json").write_text(json.dumps({"schema": "heli-sweep/1", "rows": rows}, indent=1,
                                                 default=_json_default))
    cols = list(dict.fromkeys(k for r in rows for k in r))
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: json.dumps(v) if isinstance(v, (list, tuple)) else v for k, v in r.items()})
    return [out / "results.json", out / "results.csv"]


def sweep_from(grid: list[str] | None, file: str | None, controllers: str, samples: int, seed: int) -> Sweep:
    """A :class:`Sweep` from the command line (``grid`` axes) or a YAML file (``axes: {name: values}``,
    optional ``controllers``, ``samples``, ``seed``, ``fixed: {name: value}``)."""
    names = tuple(c.strip() for c in controllers.split(",") if c.strip())
    if file is None:
        return Sweep(tuple(parse_axis(g) for g in grid or ()), names, samples, seed)
    doc = yaml.safe_load(Path(file).read_text()) or {}
    if not isinstance(doc, dict) or not isinstance(doc.get("axes"), dict):
        raise ValueError(f"{file}: a sweep file has 'axes: {{name: values, ...}}'")
    unknown = set(doc) - {"axes", "controllers", "samples", "seed", "fixed"}
    if unknown:
        raise ValueError(f"{file}: unknown keys {sorted(unknown)} (axes, controllers, samples, seed, fixed)")
    axes = []
    for name, v in doc["axes"].items():
        text = v if isinstance(v, str) else json.dumps(v if isinstance(v, list) else [v])
        axes.append(parse_axis(f"{name}={text}"))
    fixed = {}
    for name, v in (doc.get("fixed") or {}).items():
        fixed[name] = _checked(_spec(name), v, name)
        fixed[name] = list(fixed[name]) if isinstance(fixed[name], tuple) else fixed[name]
    ctl = doc.get("controllers", list(names))
    return Sweep(tuple(axes), tuple(ctl), int(doc.get("samples", samples)), int(doc.get("seed", seed)), fixed)


def sweep_key(jobs: list[dict], sweep: "Sweep | None" = None) -> str:
    """A name for a sweep's directory: its axes' names, then a hash of its jobs' keys (the same sweep, the same
    directory: a sweep resumes where it stopped), e.g. ``uncertainty-disturbance_amplitude-3f2a1c9e0b``."""
    digest = hashlib.sha1("".join(j["key"] for j in jobs).encode()).hexdigest()[:10]
    names = "-".join(a.name for a in sweep.axes) if sweep is not None and sweep.axes else ""
    return f"{names[:60]}-{digest}" if names else digest


def write_outputs(rows: list[dict], sweep: Sweep, out: Path, axes=None, title: str = "") -> list[Path]:
    """Results (JSON, CSV), the summary (JSON) and the figures; ``axes``: the heat maps' two axes."""
    from heli_control.figures import write_sweep_figures

    paths = write_results(rows, out)
    (out / "summary.json").write_text(json.dumps(summary(rows), indent=1))
    paths.append(out / "summary.json")
    names = [a.name for a in sweep.axes]
    x, y = axes if axes else (names + names)[:2] if names else ("controller", "controller")
    paths += write_sweep_figures(rows, x, y, out, title, names={a: axis_label(a) for a in (x, y)})
    return paths


def axis_label(name: str) -> str:
    """What a figure calls a sweep axis: its name with the unit its spec gives (``disturbance_amplitude
    (rad/s^2)``), the symbol where the paper has one."""
    symbols = {"uncertainty": "uncertainty c (dL = c L)", "k1": "K1", "k2": "K2", "kc": "Kc (rad)"}
    if name in symbols:
        return symbols[name]
    spec = SCENARIO_SPECS.get(name)
    if spec is None:
        return name
    unit = spec.description.rsplit(", ", 1)[-1].split(" (")[0] if ", " in spec.description else ""
    return f"{name} ({unit})" if unit and " " not in unit else name


def bound_text(sweep: Sweep) -> str:
    """The physical limit beside the envelope: the largest disturbance ±24 V can cancel, per uncertainty."""
    cs = next((a.values for a in sweep.axes if a.name == "uncertainty"), (-0.6,))
    from heli_control.experiment import disturbance_bound

    parts = [f"c {c:+.1f}: {disturbance_bound(uncertainty=c):.2f}" for c in cs]
    return "largest disturbance amplitude +/-24 V can cancel along the reference (rad/s^2): " + ", ".join(parts)


# -- the named studies -----------------------------------------------------------------------------
#: ``heli sweep --study NAME``: the axes and controllers of a named study (docs/batch-and-sweeps.md reports robustness).
STUDIES = {
    "robustness": Sweep(axes=(
        Axis("uncertainty", tuple(round(-0.6 + 0.1 * i, 12) for i in range(13))),
        Axis("disturbance_amplitude", (0.0, 1.0, 2.0, 3.0, 4.0)),
        Axis("x0", ((0.0, 0.0), (0.25, -0.2))),
    ), controllers=tuple(CONTROLLERS)),
}
