"""The performance targets (set for a 2-core lab PC) and the soak's, as (what, measured value, is it met)."""

from __future__ import annotations

def _sweep_text(w: dict) -> str:
    projected = f" (projected from {w['jobs']} runs)" if w["projected"] else ""
    return f"{w['study_s']:.1f} s{projected}, {w['runs_per_s']:.1f} runs/s, {w['failed']} failed"


#: The project's performance targets (set for a 2-core lab PC): (what, measured value from the results, is it met).
TARGETS = {
    "500 Hz separate: fresh >= 99.5 %, p99 jitter <= 0.5 ms": lambda r: (
        f"{r['realtime_500_separate']['fresh_pct']:.2f} %, {r['realtime_500_separate']['jitter_ms_p99']:.3f} ms",
        r["realtime_500_separate"]["fresh_pct"] >= 99.5 and r["realtime_500_separate"]["jitter_ms_p99"] <= 0.5),
    "1 kHz composed: fresh >= 99.5 %": lambda r: (
        f"{r['realtime_1000_composed']['fresh_pct']:.2f} %", r["realtime_1000_composed"]["fresh_pct"] >= 99.5),
    "lockstep separate >= 2000 steps/s": lambda r: (
        f"{r['lockstep_separate']['steps_per_s']:.0f}", r["lockstep_separate"]["steps_per_s"] >= 2000),
    "lockstep separate >= 60 % of the round-trip ceiling (same bench run: the loop's ring, measured)": lambda r: (
        f"{r['lockstep_separate']['steps_per_s']:.0f} steps/s = "
        f"{100.0 * r['lockstep_separate']['steps_per_s'] / r['dds_ring']['steps_per_s']:.0f} % "
        f"of {r['dds_ring']['steps_per_s']:.0f} ("
        f"{100.0 * r['lockstep_separate']['steps_per_s'] / r['dds_round_trip']['lockstep_ceiling_steps_per_s']:.0f} % "
        f"of the ping-pong's 1 / (1.5 RTT) = {r['dds_round_trip']['lockstep_ceiling_steps_per_s']:.0f})",
        r["lockstep_separate"]["steps_per_s"] >= 0.6 * r["dds_ring"]["steps_per_s"]),
    "lockstep composed >= 8000 steps/s": lambda r: (
        f"{r['lockstep_composed']['steps_per_s']:.0f}", r["lockstep_composed"]["steps_per_s"] >= 8000),
    "IRLC step <= 30 us (p50)": lambda r: (
        f"{r['controllers']['irlc']['p50_us']:.1f} us", r["controllers"]["irlc"]["p50_us"] <= 30.0),
    "30 s batch (the compiled loop) <= 0.1 s (median of 5)": lambda r: (
        f"{r['batch']['batch_30s_s']['median']:.3f} s ({r['batch']['batch_30s_s']['min']:.3f}-"
        f"{r['batch']['batch_30s_s']['max']:.3f})", r["batch"]["batch_30s_s"]["median"] <= 0.1),
    "loop step: the whole compiled loop <= 1.5 x the IRLC step alone (medians)": lambda r: (
        f"{r['batch']['loop_step_us']['median']:.2f} us against {r['batch']['irlc_step_us']['median']:.2f} us "
        f"({r['batch']['loop_step_us']['median'] / r['batch']['irlc_step_us']['median']:.2f} x)",
        r["batch"]["loop_step_us"]["median"] <= 1.5 * r["batch"]["irlc_step_us"]["median"]),
    "sweep: the robustness study's 520 runs of 30 s <= 60 s (default workers)": lambda r: (
        _sweep_text(r["batch"]["sweep"]),
        r["batch"]["sweep"]["study_s"] <= 60.0 and r["batch"]["sweep"]["failed"] == 0),
    "recorder: no losses": lambda r: (f"{r['recorder_500']['lost']} lost", r["recorder_500"]["lost"] == 0),
    "recorder at 500 Hz, every topic: <= 10 % of a core": lambda r: (
        f"{r['recorder_500']['cpu_pct']['heli_recorder']:.1f} %",
        r["recorder_500"]["cpu_pct"]["heli_recorder"] <= 10.0),
    "hardware composed + recorder: fresh >= 99.5 %, latency p99 <= 1 ms": lambda r: (
        f"{r['hardware_composed_recorded']['fresh_pct']:.2f} %, "
        f"{r['hardware_composed_recorded']['latency_ms_p99']:.3f} ms",
        r["hardware_composed_recorded"]["fresh_pct"] >= 99.5
        and r["hardware_composed_recorded"]["latency_ms_p99"] <= 1.0),
    "hardware composed + recorder, --rt: fresh >= 99.5 %, latency p99 <= 1 ms": lambda r: (
        f"{r['hardware_composed_recorded_rt']['fresh_pct']:.2f} %, "
        f"{r['hardware_composed_recorded_rt']['latency_ms_p99']:.3f} ms",
        r["hardware_composed_recorded_rt"]["fresh_pct"] >= 99.5
        and r["hardware_composed_recorded_rt"]["latency_ms_p99"] <= 1.0),
    "hardware separate + recorder: fresh >= 97 %": lambda r: (
        f"{r['hardware_separate_recorded']['fresh_pct']:.2f} %", r["hardware_separate_recorded"]["fresh_pct"] >= 97.0),
    "live view: fresh within 0.5 points of the run without it (500 Hz separate, one client on every channel)":
        lambda r: (f"{r['live_500_separate']['fresh_pct']:.2f} % against "
                   f"{r['realtime_500_separate']['fresh_pct']:.2f} %",
                   r["live_500_separate"]["fresh_pct"] >= r["realtime_500_separate"]["fresh_pct"] - 0.5),
    "two hosts (split hardware graph + recorder): fresh within 2 points of the one-host separate graph, no losses":
        lambda r: (f"{r['hardware_split_recorded']['fresh_pct']:.2f} % against "
                   f"{r['hardware_separate_recorded']['fresh_pct']:.2f} %, {r['hardware_split_recorded']['lost']} lost",
                   r["hardware_split_recorded"]["fresh_pct"] >= r["hardware_separate_recorded"]["fresh_pct"] - 2.0
                   and r["hardware_split_recorded"]["lost"] == 0),
    "recorded composed lockstep: no losses": lambda r: (
        f"{r['recorded_lockstep_composed']['lost']} lost at "
        f"{r['recorded_lockstep_composed']['steps_per_s']:.0f} steps/s", r["recorded_lockstep_composed"]["lost"] == 0),
}


#: The soak's targets: (what, measured value, is it met).
SOAK_TARGETS = {
    "every minute fresh >= 99.5 %": lambda r: (
        f"worst minute {min(m['fresh_pct'] for m in r['minutes']):.2f} %",
        all(m["fresh_pct"] >= 99.5 for m in r["minutes"])),
    "RSS growth <= 5 % (every process)": lambda r: (
        ", ".join(f"{k.replace('heli_', '')} {v:+.1f} %" for k, v in r["rss_growth_pct"].items()),
        all(v <= 5.0 for v in r["rss_growth_pct"].values())),
    "no losses": lambda r: (f"{r['lost']} lost", r["lost"] == 0),
}


def verdicts(res: dict) -> dict[str, tuple[str, bool]]:
    """Each target's measured value and whether it is met (a missing figure: not met)."""
    out = {}
    for name, judge in TARGETS.items():
        try:
            out[name] = judge(res)
        except (KeyError, TypeError, ValueError):
            out[name] = ("n/a", False)
    return out
