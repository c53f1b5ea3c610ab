"""scripts/heli bench: how close the project is to what this machine allows (reports; asserts nothing).

Every figure comes from a real run: graphs through the orchestrator (real processes, real DDS), the
plant's and the nodes' own /diagnostics, CPU from /proc, the controller timed in the batch loop, and
the recorder's bag against the publishers' own counts.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np

#: The targets of issue 6 (2-core machine).
TARGETS = {
    "realtime_500_separate": "fresh >= 99.5 %, p99 jitter <= 0.5 ms",
    "realtime_1000_composed": "fresh >= 99.5 %",
    "lockstep_separate": ">= 2000 steps/s",
    "lockstep_composed": ">= 8000 steps/s",
    "irlc_step": "<= 30 us",
    "batch_30s": "<= 1 s",
    "recorder": "no losses",
}


def _graph(duration: float, lockstep: bool, composed: bool, rate: float = 500.0, record: str | None = None) -> dict:
    from orchestrate import RunOptions, run_graph

    sets = [f"heli_sim.rate_hz={rate!r}"] if rate != 500.0 else []
    result: dict = {}
    code = run_graph(RunOptions(duration=duration, lockstep=lockstep, composed=composed, sets=sets, record=record,
                                timeout=duration * 20 + 120), result)
    sim = result.get("status", {}).get("heli_sim", {})
    f = lambda k: float(sim[k]) if k in sim else math.nan  # noqa: E731
    fresh, stale = f("fresh"), f("stale")
    out = {"exit_code": code, "steps_per_s": f("steps_per_s"),
           "fresh_pct": 100.0 * fresh / (fresh + stale) if fresh + stale > 0 else math.nan,
           "period_ms_p50": f("period_ms_p50"), "period_ms_p99": f("period_ms_p99"), "period_ms_max": f("period_ms_max"),
           "latency_ms_p50": f("latency_ms_p50"), "latency_ms_p99": f("latency_ms_p99"),
           "cpu_pct": {k: 100.0 * v for k, v in result.get("cpu", {}).items()}}
    if not math.isnan(out["period_ms_p50"]):
        out["jitter_ms_p99"] = out["period_ms_p99"] - 1e3 / rate
    return out


def _controllers(duration: float) -> dict:
    from heli_control.controllers import CONTROLLERS
    from heli_control.experiment import Scenario, run

    out = {}
    for name in CONTROLLERS:
        tr = run(name, Scenario(duration=duration))
        us = tr.step_ns[1:] / 1000.0
        out[name] = {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99))}
    t0 = time.perf_counter()
    run("irlc", Scenario(duration=30.0))
    out["batch_30s_wall_s"] = time.perf_counter() - t0
    return out


def _recorder(duration: float) -> dict:
    from heli_bag import published_vs_recorded

    with tempfile.TemporaryDirectory(prefix="heli-bench-") as tmp:
        bag = str(Path(tmp) / "bag")
        g = _graph(duration, lockstep=False, composed=False, record=bag)
        counts = published_vs_recorded(bag)
    g["published_recorded"] = {t: list(v) for t, v in counts.items()}
    g["lost"] = sum(p - r for p, r in counts.values())
    return g


def run_bench(quick: bool = False) -> dict:
    d = 4.0 if quick else 20.0
    res = {"machine": {"cpus": os.cpu_count()}, "duration_s": d, "quick": quick}
    res["controllers"] = _controllers(2.0 if quick else 10.0)
    for rate in (500.0, 1000.0):
        for composed in (False, True):
            key = f"realtime_{int(rate)}_{'composed' if composed else 'separate'}"
            res[key] = _graph(d, lockstep=False, composed=composed, rate=rate)
    for composed in (False, True):
        key = f"lockstep_{'composed' if composed else 'separate'}"
        res[key] = _graph(d, lockstep=True, composed=composed)
        res[key]["ratio_to_real_time"] = res[key]["steps_per_s"] / 500.0
    res["recorder_500"] = _recorder(d)
    return res


def _fmt(v, spec="{:.2f}") -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else spec.format(v)


def table(res: dict) -> str:
    lines = [f"bench on {res['machine']['cpus']} CPUs, {res['duration_s']:g} s per graph run"
             f"{' (quick)' if res['quick'] else ''}", ""]
    head = f"{'graph':26s} {'steps/s':>8s} {'fresh %':>8s} {'per p50':>8s} {'per p99':>8s} {'per max':>8s} " \
           f"{'lat p50':>8s} {'lat p99':>8s}  CPU % per node"
    lines += [head, "-" * len(head)]
    for key in ("realtime_500_separate", "realtime_500_composed", "realtime_1000_separate", "realtime_1000_composed",
                "lockstep_separate", "lockstep_composed", "recorder_500"):
        g = res[key]
        cpu = ", ".join(f"{k.replace('heli_', '')} {v:.0f}" for k, v in g["cpu_pct"].items() if not math.isnan(v))
        lines.append(f"{key:26s} {_fmt(g['steps_per_s'], '{:.0f}'):>8s} {_fmt(g['fresh_pct']):>8s} "
                     f"{_fmt(g['period_ms_p50'], '{:.3f}'):>8s} {_fmt(g['period_ms_p99'], '{:.3f}'):>8s} "
                     f"{_fmt(g['period_ms_max'], '{:.3f}'):>8s} {_fmt(g['latency_ms_p50'], '{:.3f}'):>8s} "
                     f"{_fmt(g['latency_ms_p99'], '{:.3f}'):>8s}  {cpu}"
                     + ("" if g["exit_code"] == 0 else f"  (exit {g['exit_code']})"))
    for key in ("lockstep_separate", "lockstep_composed"):
        lines.append(f"{key}: {res[key]['ratio_to_real_time']:.2f} x real time")
    lines.append("")
    c = res["controllers"]
    lines.append("controller step (batch loop): " + ", ".join(
        f"{k} {v['p50_us']:.1f}/{v['p99_us']:.1f} us" for k, v in c.items() if isinstance(v, dict)) + " (p50/p99)")
    lines.append(f"30 s batch run (irlc): {c['batch_30s_wall_s']:.2f} s wall")
    r = res["recorder_500"]
    lines.append("recorder at 500 Hz, published/recorded: " + ", ".join(
        f"{t} {p}/{n}" for t, (p, n) in r["published_recorded"].items()) + f"; lost {r['lost']}")
    lines.append("")
    lines.append("targets: " + "; ".join(f"{k}: {v}" for k, v in TARGETS.items()))
    return "\n".join(lines)


def cmd_bench(args) -> int:
    res = run_bench(quick=args.quick)
    print(table(res))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2, default=lambda v: None) + "\n")
        print(f"wrote {args.json}")
    return 0
