"""The bench's table: every figure, and each target's verdict."""

from __future__ import annotations

import math

from .runs import REPEATED
from .targets import verdicts


def fmt(v, spec="{:.2f}") -> str:
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else spec.format(v)


def table(res: dict) -> str:
    lines = [f"bench on {res['machine']['cpus']} CPUs, {res['duration_s']:g} s of plant time per real-time run, "
             f"{res['lockstep_separate']['plant_time_s']:g} / {res['lockstep_composed']['plant_time_s']:g} s "
             f"in lockstep separate / composed"
             f"{' (quick)' if res['quick'] else ''}", ""]
    head = f"{'graph':34s} {'steps/s':>8s} {'fresh %':>8s} {'per p50':>8s} {'per p99':>8s} {'per max':>8s} " \
           f"{'lat p50':>8s} {'lat p99':>8s}  CPU % per node"
    lines += [head, "-" * len(head)]
    for key in ("realtime_500_separate", "realtime_500_composed", "realtime_1000_separate", "realtime_1000_composed",
                "lockstep_separate", "lockstep_composed", "recorder_500", "live_500_separate",
                "recorded_lockstep_composed", "recorded_lockstep_composed_unpaced", "hardware_separate",
                "hardware_separate_recorded", "hardware_composed", "hardware_composed_recorded",
                "hardware_composed_recorded_rt", "hardware_split_recorded"):
        g = res.get(key, {})
        if "skipped" in g:
            lines.append(f"{key:34s} skipped: {g['skipped']}")
            continue
        cpu = ", ".join(f"{k.replace('heli_', '')} {v:.0f}" for k, v in g["cpu_pct"].items() if not math.isnan(v))
        lines.append(f"{key:34s} {fmt(g['steps_per_s'], '{:.0f}'):>8s} {fmt(g['fresh_pct']):>8s} "
                     f"{fmt(g['period_ms_p50'], '{:.3f}'):>8s} {fmt(g['period_ms_p99'], '{:.3f}'):>8s} "
                     f"{fmt(g['period_ms_max'], '{:.3f}'):>8s} {fmt(g['latency_ms_p50'], '{:.3f}'):>8s} "
                     f"{fmt(g['latency_ms_p99'], '{:.3f}'):>8s}  {cpu}"
                     + ("" if g["exit_code"] == 0 else f"  (exit {g['exit_code']})"))
    for key in REPEATED:
        runs = res[key].get("fresh_pct_runs", [])
        if len(runs) > 1:
            lines.append(f"{key}: fresh % of {len(runs)} runs " + " / ".join(fmt(v) for v in runs)
                         + " (the row is the median run)")
    for key in ("lockstep_separate", "lockstep_composed"):
        lines.append(f"{key}: {res[key]['ratio_to_real_time']:.2f} x real time")
    rt = res["dds_round_trip"]
    lines.append(f"rclpy round trip between two processes (nothing computed): "
                 f"p50 {fmt(rt['rtt_us_p50'], '{:.0f}')} us, "
                 f"p99 {fmt(rt['rtt_us_p99'], '{:.0f}')} us -> lockstep ceiling in separate processes "
                 f"1 / (1.5 RTT) = {fmt(rt['lockstep_ceiling_steps_per_s'], '{:.0f}')} steps/s")
    ring = res["dds_ring"]
    lines.append(f"the loop's ring, three processes (JointState -> array -> array, the loop's writers, "
                 f"nothing computed): "
                 f"p50 {fmt(ring['rtt_us_p50'], '{:.0f}')} us, p99 {fmt(ring['rtt_us_p99'], '{:.0f}')} us -> "
                 f"lockstep ceiling {fmt(ring['steps_per_s'], '{:.0f}')} steps/s")
    lines.append("")
    c = res["controllers"]
    lines.append("controller step (batch loop): " + ", ".join(
        f"{k} {v['p50_us']:.1f}/{v['p99_us']:.1f} us" for k, v in c.items() if isinstance(v, dict)) + " (p50/p99)")
    if "batch" in res:  # results before issue 31 have only the controllers' row
        lines += _batch_lines(res["batch"])
    r = res["recorder_500"]
    lines.append("recorder at 500 Hz, published/recorded: " + ", ".join(
        f"{t} {p}/{n}" for t, (p, n) in r["published_recorded"].items()) + f"; lost {r['lost']}")
    lv = res["live_500_separate"]
    lines.append(f"live view (heli_foxglove) at 500 Hz with one client on every channel: {lv['client']['channels']} "
                 f"channels, {lv['client']['messages']} messages, {fmt(lv['client']['bytes_per_s'] / 1e3, '{:.0f}')} "
                 f"kB/s served, bridge {fmt(lv['cpu_pct'].get('heli_foxglove'), '{:.1f}')} % of a core")
    for key in ("hardware_separate", "hardware_separate_recorded", "hardware_composed", "hardware_composed_recorded",
                "hardware_composed_recorded_rt", "hardware_split_recorded"):
        b = res.get(key, {}).get("budget_ms", {})
        if b:
            lines.append(f"{key} budget from the sample (p50/p99/max ms): " + ", ".join(
                f"{stage} {fmt(b.get(stage + '_ms_p50'), '{:.3f}')}/{fmt(b.get(stage + '_ms_p99'), '{:.3f}')}/"
                f"{fmt(b.get(stage + '_ms_max'), '{:.3f}')}" for stage in ("published", "answered", "written")))
    if "lost" in res.get("hardware_split_recorded", {}):
        lines.append(f"hardware_split_recorded: driver | controller + quantizer + recorder across a veth pair "
                     f"(two network namespaces, subnet discovery); lost {res['hardware_split_recorded']['lost']}")
    for key in ("recorded_lockstep_composed", "recorded_lockstep_composed_unpaced"):
        r = res[key]
        lines.append(f"{key}: {r['plant_time_s']:g} s of plant time in {r['wall_s']:.1f} s wall (start to end, "
                     f"drain included), loop {fmt(r['steps_per_s'], '{:.0f}')} steps/s, lost {r['lost']}")
    lines.append("")
    lines.append("targets:")
    for name, (value, met) in verdicts(res).items():
        lines.append(f"  {'met    ' if met else 'NOT MET'}  {name}: {value}")
    return "\n".join(lines)


def _batch_lines(b: dict) -> list[str]:
    """The batch rows: a 30 s run, the loop's step against the IRLC step alone, the sweep's throughput."""
    out = []
    sp = lambda d, f="{:.2f}": f"{fmt(d['median'], f)} ({fmt(d['min'], f)}-{fmt(d['max'], f)})"  # noqa: E731
    out.append(f"30 s batch run (irlc, compiled loop), median (min-max) of {len(b['batch_30s_s']['runs'])}: "
               f"{sp(b['batch_30s_s'], '{:.3f}')} s; per step: the whole loop {sp(b['loop_step_us'])} us, "
               f"the IRLC update alone {sp(b['irlc_step_us'])} us, the Python loop {sp(b['python_loop_step_us'])} us")
    w = b["sweep"]
    out.append(f"sweep (robustness study{', a subset' if w['projected'] else ''}): {w['jobs']} runs of 30 s in "
               f"{w['wall_s']:.1f} s = {w['runs_per_s']:.1f} runs/s -> the study's {w['study_jobs']} runs "
               f"{w['study_s']:.1f} s")
    return out
