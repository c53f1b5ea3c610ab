"""The soak: the composed emulated hardware graph with the recorder for minutes (freshness per minute, RSS,
bag size, losses)."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from .report import fmt
from .runs import graph_run
from .targets import SOAK_TARGETS


def per_minute(bag: Path) -> tuple[list[dict], list[int]]:
    """From a recorded hardware run: the driver's fresh fraction in each minute of armed time (its
    /diagnostics in the bag: cumulative fresh and stale, and ``sim_time`` = armed time) and the bag's
    bytes per minute of recording (its chunks, by their first message's log time)."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    from heli_bag.storage import chunk_sizes, iter_messages
    from heli_msgs_py.interface import NODE_NAMES, TOPICS

    ends: dict[int, tuple[int, int]] = {}  # minute -> (fresh, stale) at its last report
    for _t, _l, _p, data in iter_messages(bag, [TOPICS["diagnostics"]]):
        for st in deserialize_message(data, DiagnosticArray).status:
            if st.name != NODE_NAMES["driver"]:
                continue
            v = {kv.key: kv.value for kv in st.values}
            if "sim_time" in v and float(v["sim_time"]) > 0:  # minute m: armed time in (60 m, 60 (m + 1)] s
                ends[max(math.ceil(float(v["sim_time"]) / 60.0) - 1, 0)] = (int(v["fresh"]), int(v["stale"]))
    minutes, before = [], (0, 0)
    for m in sorted(ends):
        fresh, stale = ends[m][0] - before[0], ends[m][1] - before[1]
        minutes.append({"minute": m, "fresh": fresh, "stale": stale,
                        "fresh_pct": 100.0 * fresh / (fresh + stale) if fresh + stale else math.nan})
        before = ends[m]
    chunks = chunk_sizes(bag)
    t0 = min(start for start, _ in chunks)
    sizes: dict[int, int] = {}
    for start, length in chunks:
        m = int((start - t0) // 60_000_000_000)
        sizes[m] = sizes.get(m, 0) + length
    return minutes, [sizes.get(m, 0) for m in range(max(sizes) + 1)]


def soak(minutes: float) -> dict:
    """``heli bench --soak MINUTES``: the composed emulated hardware graph with the recorder for
    ``minutes`` of armed time: freshness per minute, every process's RSS when the graph was up and at
    the end, bag bytes per minute, messages lost."""
    from heli_bag.counts import counts_of_bag

    with tempfile.TemporaryDirectory(prefix="heli-soak-") as tmp:
        bag = Path(tmp) / "bag"
        res = graph_run(minutes * 60.0, lockstep=False, composed=True, record=str(bag), hardware=True)
        counts = counts_of_bag(bag)
        res["minutes"], res["bag_bytes_per_minute"] = per_minute(bag)
    res["soak_minutes"] = minutes
    res["lost"] = sum(p - r for p, r in counts.values())
    res["rss_growth_pct"] = {k: 100.0 * (end / up - 1.0) for k, (up, end) in res["rss_mb"].items() if up > 0}
    return res


def _last_per_minute(timeline) -> list[float]:
    """The last ``(wall s, MiB)`` sample of each minute of a process's life, in MiB."""
    last: dict[int, float] = {}
    for t, mb in timeline:
        last[int(t // 60.0)] = mb
    return [last[m] for m in sorted(last)]


def soak_table(res: dict) -> str:
    lines = [f"soak: composed emulated hardware graph + recorder, {res['soak_minutes']:g} min of armed time "
             f"(exit {res['exit_code']}, {res['wall_s']:.0f} s wall)", "",
             f"{'minute':>6s} {'fresh %':>8s} {'stale':>6s} {'bag MB':>7s}"]
    sizes = res["bag_bytes_per_minute"]
    for m in res["minutes"]:
        size = sizes[m["minute"]] / 1e6 if m["minute"] < len(sizes) else math.nan
        lines.append(f"{m['minute']:6d} {fmt(m['fresh_pct']):>8s} {m['stale']:6d} {fmt(size):>7s}")
    lines.append("")
    lines.append("RSS MiB (graph up -> end): " + ", ".join(
        f"{k.replace('heli_', '')} {up:.1f} -> {end:.1f}" for k, (up, end) in res["rss_mb"].items()))
    for k, timeline in res.get("rss_timeline_mb", {}).items():
        lines.append(f"RSS MiB of {k.replace('heli_', '')}, the last sample of each minute of its life: "
                     + " ".join(f"{mb:.1f}" for mb in _last_per_minute(timeline)))
    lines.append("CPU % per process: " + ", ".join(
        f"{k.replace('heli_', '')} {v:.1f}" for k, v in res["cpu_pct"].items() if not math.isnan(v)))
    lines.append(f"latency p50/p99 {fmt(res['latency_ms_p50'], '{:.3f}')}/{fmt(res['latency_ms_p99'], '{:.3f}')} ms,"
                 f" lost {res['lost']}")
    lines.append("")
    lines.append("targets:")
    for name, judge in SOAK_TARGETS.items():
        try:
            value, met = judge(res)
        except (KeyError, TypeError, ValueError):
            value, met = "n/a", False
        lines.append(f"  {'met    ' if met else 'NOT MET'}  {name}: {value}")
    return "\n".join(lines)
