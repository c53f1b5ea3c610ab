"""``heli bench``: how close the project is to what the machine it runs on allows (reports; asserts nothing).

Every figure comes from a real run: graphs through the orchestrator (real processes, real DDS), the
plant's and the nodes' own /diagnostics, CPU from /proc, the controller timed in the batch loop, and
the recorder's bag against the publishers' own counts.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from heli_nodekit import dds

from .procs import stop_process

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
    "30 s batch <= 1 s": lambda r: (
        f"{r['controllers']['batch_30s_wall_s']:.2f} s", r["controllers"]["batch_30s_wall_s"] <= 1.0),
    "recorder: no losses": lambda r: (f"{r['recorder_500']['lost']} lost", r["recorder_500"]["lost"] == 0),
    "recorder at 500 Hz, every topic: <= 10 % of a core": lambda r: (
        f"{r['recorder_500']['cpu_pct']['heli_recorder']:.1f} %", r["recorder_500"]["cpu_pct"]["heli_recorder"] <= 10.0),
    "hardware composed + recorder: fresh >= 99.5 %, latency p99 <= 1 ms": lambda r: (
        f"{r['hardware_composed_recorded']['fresh_pct']:.2f} %, {r['hardware_composed_recorded']['latency_ms_p99']:.3f} ms",
        r["hardware_composed_recorded"]["fresh_pct"] >= 99.5 and r["hardware_composed_recorded"]["latency_ms_p99"] <= 1.0),
    "hardware composed + recorder, --rt: fresh >= 99.5 %, latency p99 <= 1 ms": lambda r: (
        f"{r['hardware_composed_recorded_rt']['fresh_pct']:.2f} %, "
        f"{r['hardware_composed_recorded_rt']['latency_ms_p99']:.3f} ms",
        r["hardware_composed_recorded_rt"]["fresh_pct"] >= 99.5
        and r["hardware_composed_recorded_rt"]["latency_ms_p99"] <= 1.0),
    "hardware separate + recorder: fresh >= 97 %": lambda r: (
        f"{r['hardware_separate_recorded']['fresh_pct']:.2f} %", r["hardware_separate_recorded"]["fresh_pct"] >= 97.0),
    "live view: fresh within 0.5 points of the run without it (500 Hz separate, one client on every channel)":
        lambda r: (f"{r['live_500_separate']['fresh_pct']:.2f} % against {r['realtime_500_separate']['fresh_pct']:.2f} %",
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


def verdicts(res: dict) -> dict[str, tuple[str, bool]]:
    """Each target's measured value and whether it is met (a missing figure: not met)."""
    out = {}
    for name, judge in TARGETS.items():
        try:
            out[name] = judge(res)
        except (KeyError, TypeError, ValueError):
            out[name] = ("n/a", False)
    return out


def _graph(duration: float, lockstep: bool, composed: bool, rate: float = 500.0, record: str | None = None,
           sets: tuple[str, ...] = (), hardware: bool = False, rt: bool = False, live: int | None = None) -> dict:
    from .orchestrate import RunOptions, run_graph

    plant = "heli_driver" if hardware else "heli_sim"
    sets = [*sets] + ([f"{plant}.rate_hz={rate!r}"] if rate != 500.0 else [])
    result: dict = {}
    t0 = time.monotonic()
    code = run_graph(RunOptions(duration=duration, lockstep=lockstep, composed=composed, sets=sets, record=record,
                                hardware=hardware, emulated=hardware, arm=hardware, rt=rt, live=live,
                                timeout=duration * 20 + 120), result)
    sim = result.get("status", {}).get(plant, {})
    f = lambda k: float(sim[k]) if k in sim else math.nan  # noqa: E731
    fresh, stale = f("fresh"), f("stale")
    out = {"exit_code": code, "steps_per_s": f("steps_per_s"),
           "fresh_pct": 100.0 * fresh / (fresh + stale) if fresh + stale > 0 else math.nan,
           "period_ms_p50": f("period_ms_p50"), "period_ms_p99": f("period_ms_p99"), "period_ms_max": f("period_ms_max"),
           "latency_ms_p50": f("latency_ms_p50"), "latency_ms_p99": f("latency_ms_p99"),
           "cpu_pct": {k: 100.0 * v for k, v in result.get("cpu", {}).items()},
           "rss_mb": {k: list(v) for k, v in result.get("rss_mb", {}).items()},
           "rss_timeline_mb": {k: [list(x) for x in v] for k, v in result.get("rss_timeline", {}).items()},
           "wall_s": time.monotonic() - t0}
    if not math.isnan(out["period_ms_p50"]):
        out["jitter_ms_p99"] = out["period_ms_p99"] - 1e3 / rate
    if hardware:  # the driver's deadline budget, from the sample (heli_driver.loop)
        out["budget_ms"] = {k: f(k) for k in sorted(sim) if k.split("_ms_")[0] in ("published", "answered", "written")}
    return out


#: The real-time graphs with a target run this often: one 20 s run's fresh fraction varies by a few
#: tenths of a percent with the host (stalls of 10-50 ms), so the row is the median run.
REPEATS = 3
REPEATED = ("realtime_500_separate", "realtime_1000_composed", "live_500_separate", "hardware_separate_recorded")


def _median_run(n: int, duration: float, composed: bool, rate: float) -> dict:
    """``n`` real-time runs; the one with the median fresh fraction, with every run's fraction."""
    return _median_of([_graph(duration, lockstep=False, composed=composed, rate=rate) for _ in range(n)])


def _median_of(runs: list[dict]) -> dict:
    """The run with the median fresh fraction, with every run's fraction (``fresh_pct_runs``); a recorded
    row's ``lost`` is every run's together (a loss in any run is not hidden by the median)."""
    n = len(runs)
    fresh = [r["fresh_pct"] for r in runs]
    order = sorted(range(n), key=lambda i: (math.isnan(fresh[i]), fresh[i]))
    out = dict(runs[order[n // 2]])
    out["fresh_pct_runs"] = fresh
    if all("lost" in r for r in runs):
        out["lost"] = sum(r["lost"] for r in runs)
    return out


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _live_client(port: int, done, counts: dict) -> None:
    """A Foxglove client that subscribes to every channel advertised and counts what it receives."""
    import json

    from websockets.sync.client import connect

    while not done.is_set():
        try:
            with connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=2) as ws:
                counts["connected_at"] = time.monotonic()
                next_id = 1
                while not done.is_set():
                    try:
                        m = ws.recv(timeout=0.5)
                    except TimeoutError:
                        continue
                    if isinstance(m, bytes):
                        if m[0] == 0x01:
                            counts["messages"] += 1
                            counts["bytes"] += len(m)
                        continue
                    d = json.loads(m)
                    if d.get("op") == "advertise":
                        subs = [{"id": next_id + i, "channelId": c["id"]} for i, c in enumerate(d["channels"])]
                        next_id += len(subs)
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                        counts["channels"] += len(subs)
                counts["ended_at"] = time.monotonic()
                return
        except Exception:  # noqa: BLE001 -- not up yet (refused, handshake) or gone: try again
            time.sleep(0.2)


def _live(duration: float) -> dict:
    """The sim at 500 Hz, separate, with heli_foxglove and one client subscribed to every channel."""
    import threading

    port = _free_port()
    done = threading.Event()
    counts = {"messages": 0, "bytes": 0, "channels": 0}
    t = threading.Thread(target=_live_client, args=(port, done, counts), daemon=True)
    t.start()
    try:
        g = _graph(duration, lockstep=False, composed=False, live=port)
    finally:
        done.set()
        t.join(5.0)
    span = counts.get("ended_at", time.monotonic()) - counts.get("connected_at", time.monotonic())
    g["client"] = {"channels": counts["channels"], "messages": counts["messages"],
                   "bytes_per_s": counts["bytes"] / span if span > 0 else math.nan}
    return g


def _median_live(n: int, duration: float) -> dict:
    return _median_of([_live(duration) for _ in range(n)])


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


def _recorder(duration: float, lockstep: bool = False, composed: bool = False, sets: tuple[str, ...] = (),
              hardware: bool = False, rt: bool = False) -> dict:
    from heli_bag.counts import counts_of_bag

    with tempfile.TemporaryDirectory(prefix="heli-bench-") as tmp:
        bag = str(Path(tmp) / "bag")
        g = _graph(duration, lockstep=lockstep, composed=composed, record=bag, sets=sets, hardware=hardware, rt=rt)
        counts = counts_of_bag(bag)
    g["published_recorded"] = {t: list(v) for t, v in counts.items()}
    g["lost"] = sum(p - r for p, r in counts.values())
    return g


def _split(duration: float) -> dict:
    """The emulated hardware graph split across two hosts (heli_bringup.netns: two network namespaces and a
    veth pair): heli_driver on one, heli_controller + heli_quantizer + heli_recorder on the other, subnet
    discovery; the figures are the driver's last /diagnostics in the bag.  Skipped (with the reason)
    where namespaces cannot be made."""
    from heli_bag.counts import counts_of_bag, last_statuses

    from .netns import VethPair, unavailable

    why = unavailable()
    if why:
        return {"skipped": why}
    env = dds.own_settings_removed(os.environ)
    run = [sys.executable, "-m", "heli_bringup", "run", "hardware", "--discovery", "subnet"]
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="heli-bench-") as tmp, VethPair() as pair:
        bag = Path(tmp) / "bag"
        quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        procs = [subprocess.Popen([*pair.prefix("b"), *run, "--only", "heli_controller,heli_quantizer",
                                   "--record", str(bag)], **quiet)]
        codes = []
        try:
            procs.append(subprocess.Popen([*pair.prefix("a"), *run, "--emulated", "--only", "heli_driver",
                                           "--duration", f"{duration:g}"], **quiet))
            for p in reversed(procs):  # the driver's side ends the run, the recording side follows
                try:
                    codes.append(p.wait(duration * 20 + 120))
                except subprocess.TimeoutExpired:
                    codes.append(1)  # stopped below
                    break
        finally:  # a timeout or Ctrl-C: stop both sides as the user would (SIGINT), then for good
            for p in procs:
                stop_process(p)
        if not (bag / "metadata.yaml").is_file():
            return {"exit_code": max(codes, key=abs), "skipped": "no bag (see heli run ... --only)"}
        sim = last_statuses(bag).get("heli_driver", {})
        counts = counts_of_bag(bag)
    f = lambda k: float(sim[k]) if k in sim else math.nan  # noqa: E731
    fresh, stale = f("fresh"), f("stale")
    return {"exit_code": max(codes, key=abs), "steps_per_s": f("loop_rate_hz"),
            "fresh_pct": 100.0 * fresh / (fresh + stale) if fresh + stale > 0 else math.nan,
            "period_ms_p50": f("period_ms_p50"), "period_ms_p99": f("period_ms_p99"), "period_ms_max": f("period_ms_max"),
            "latency_ms_p50": f("latency_ms_p50"), "latency_ms_p99": f("latency_ms_p99"), "cpu_pct": {},
            "budget_ms": {k: f(k) for k in sorted(sim) if k.split("_ms_")[0] in ("published", "answered", "written")},
            "lost": sum(p - r for p, r in counts.values()), "wall_s": time.monotonic() - t0}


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


def _per_minute(bag: Path) -> tuple[list[dict], list[int]]:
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
        res = _graph(minutes * 60.0, lockstep=False, composed=True, record=str(bag), hardware=True)
        counts = counts_of_bag(bag)
        res["minutes"], res["bag_bytes_per_minute"] = _per_minute(bag)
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
        lines.append(f"{m['minute']:6d} {_fmt(m['fresh_pct']):>8s} {m['stale']:6d} {_fmt(size):>7s}")
    lines.append("")
    lines.append("RSS MiB (graph up -> end): " + ", ".join(
        f"{k.replace('heli_', '')} {up:.1f} -> {end:.1f}" for k, (up, end) in res["rss_mb"].items()))
    for k, timeline in res.get("rss_timeline_mb", {}).items():
        lines.append(f"RSS MiB of {k.replace('heli_', '')}, the last sample of each minute of its life: "
                     + " ".join(f"{mb:.1f}" for mb in _last_per_minute(timeline)))
    lines.append("CPU % per process: " + ", ".join(
        f"{k.replace('heli_', '')} {v:.1f}" for k, v in res["cpu_pct"].items() if not math.isnan(v)))
    lines.append(f"latency p50/p99 {_fmt(res['latency_ms_p50'], '{:.3f}')}/{_fmt(res['latency_ms_p99'], '{:.3f}')} ms,"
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


_PING, _PONG = "/heli_bench/ping", "/heli_bench/pong"


def _hop_topic(i: int) -> str:
    """The topic into process ``i`` of the ring (0: the measuring one)."""
    return _PONG if i == 0 else (_PING if i == 1 else f"/heli_bench/hop{i}")


def _spin_until(ex, cond, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)


def _message(kind: str):
    """What one hop carries: ``joint_state`` as the plant's measurement, ``array`` a 4-element
    Float64MultiArray (a command's size)."""
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import fill_joint_state, make_joint_state

    if kind == "joint_state":
        return fill_joint_state(make_joint_state(), 1, (0.1, 0.2), (0.3, 0.4))
    return Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0])


def _echo(seconds: float, topic_in: str, topic_out: str, kind_in: str, kind_out: str, loop_writer: bool) -> None:
    """A child process of :func:`_round_trip`: answer every message on ``topic_in`` with one on
    ``topic_out``, nothing computed."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from heli_msgs_py.interface import CONTROL_QOS, LOOP_WRITER_QOS

    dds.init()
    node = rclpy.create_node(f"heli_bench_echo_{topic_in.rsplit('/', 1)[-1]}")
    answer = _message(kind_out)
    pub = node.create_publisher(type(answer), topic_out, LOOP_WRITER_QOS if loop_writer else CONTROL_QOS)
    node.create_subscription(type(_message(kind_in)), topic_in, lambda _m: pub.publish(answer), CONTROL_QOS)
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        _spin_until(ex, lambda: False, seconds)
    except ExternalShutdownException:  # SIGTERM from _round_trip
        pass
    rclpy.try_shutdown()


def _round_trip(seconds: float, hops: int = 2, kinds: tuple[str, ...] | None = None, loop_writers: bool = False
                ) -> dict:
    """The floor under the separate-process graph: rclpy messages around a ring of ``hops`` processes
    (this one and ``hops - 1`` children; hop ``i`` carries ``kinds[i]``), the loop's executor and reader
    QoS (writers too with ``loop_writers``: keep-all), nothing computed.  Two hops: the ping-pong, from
    which three one-way hops per lockstep step (plant -> controller -> quantizer -> plant) would give
    1 / (1.5 RTT); three hops with the loop's message types and writers: that ring itself, measured — on
    two cores its three processes also wait for a core, which the ping-pong's two never do."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from heli_msgs_py.interface import CONTROL_QOS, LOOP_WRITER_QOS

    kinds = kinds or ("array",) * hops
    children = [subprocess.Popen([sys.executable, "-m", __name__, "echo", str(seconds + 30.0), _hop_topic(i),
                                  _hop_topic((i + 1) % hops), kinds[i - 1], kinds[i], str(int(loop_writers))])
                for i in range(1, hops)]
    dds.init()
    try:
        node = rclpy.create_node("heli_bench_ping")
        msg = _message(kinds[0])
        pub = node.create_publisher(type(msg), _PING, LOOP_WRITER_QOS if loop_writers else CONTROL_QOS)
        rtt: list[float] = []
        sent = [0.0]

        def back(_m):
            now = time.perf_counter()
            rtt.append(now - sent[0])
            sent[0] = now
            pub.publish(msg)

        node.create_subscription(type(_message(kinds[-1])), _PONG, back, CONTROL_QOS)
        ex = EventsExecutor()
        ex.add_node(node)
        _spin_until(ex, lambda: all(node.count_publishers(_hop_topic(i)) > 0 for i in range(hops))
                    and pub.get_subscription_count() > 0, 30.0)
        _spin_until(ex, lambda: False, 1.0)  # let discovery settle
        sent[0] = time.perf_counter()
        pub.publish(msg)
        _spin_until(ex, lambda: False, seconds)
    finally:
        rclpy.try_shutdown()
        for child in children:
            stop_process(child, signal.SIGTERM, 10.0)
    us = np.array(rtt) * 1e6
    p50 = float(np.percentile(us, 50)) if len(us) else math.nan
    out = {"round_trips": len(us), "rtt_us_p50": p50, "rtt_us_p99": float(np.percentile(us, 99)) if len(us) else math.nan}
    if hops == 2:
        out["lockstep_ceiling_steps_per_s"] = 1e6 / (1.5 * p50)
    else:
        out["steps_per_s"] = 1e6 / p50
    return out


def run_bench(quick: bool = False) -> dict:
    d = 4.0 if quick else 20.0
    res = {"machine": {"cpus": os.cpu_count()}, "duration_s": d, "quick": quick}
    res["controllers"] = _controllers(2.0 if quick else 10.0)
    res["dds_round_trip"] = _round_trip(2.0 if quick else 5.0)
    res["dds_ring"] = _round_trip(2.0 if quick else 5.0, hops=3, kinds=("joint_state", "array", "array"),
                                  loop_writers=True)
    for rate in (500.0, 1000.0):
        for composed in (False, True):
            key = f"realtime_{int(rate)}_{'composed' if composed else 'separate'}"
            res[key] = _median_run(REPEATS if key in REPEATED else 1, d, composed=composed, rate=rate)
    for composed in (False, True):
        key = f"lockstep_{'composed' if composed else 'separate'}"
        plant_time = d * (10.0 if composed else 3.0)  # each lockstep run lasts about d of wall time or more
        res[key] = _graph(plant_time, lockstep=True, composed=composed)
        res[key]["plant_time_s"] = plant_time
        res[key]["ratio_to_real_time"] = res[key]["steps_per_s"] / 500.0
    res["recorder_500"] = _recorder(d)
    res["live_500_separate"] = _median_live(REPEATS, d)  # against realtime_500_separate (also a median of 3)
    # lockstep while recording: the plant waits for the recorder (heli_sim wait_for_recorder); unpaced, the
    # loop runs ahead and the keep-all queues hold what the recorder has not written yet
    for key, sets in (("recorded_lockstep_composed", ()),
                      ("recorded_lockstep_composed_unpaced", ("heli_sim.wait_for_recorder=false",))):
        res[key] = _recorder(d * 2.0, lockstep=True, composed=True, sets=sets)
        res[key]["plant_time_s"] = d * 2.0
    # the emulated hardware graph (armed d s), separate and composed, each without and with the recorder
    for composed in (False, True):
        shape = "composed" if composed else "separate"
        res[f"hardware_{shape}"] = _graph(d, lockstep=False, composed=composed, hardware=True)
        key = f"hardware_{shape}_recorded"
        res[key] = _median_of([_recorder(d, composed=composed, hardware=True)
                               for _ in range(REPEATS if key in REPEATED else 1)])
    # the default hardware graph as a lab would run it: --rt (SCHED_FIFO 50 for the board loop, memory locked)
    res["hardware_composed_recorded_rt"] = _recorder(d, composed=True, hardware=True, rt=True)
    # two PCs: the driver on one host, the rest on another (two network namespaces), beside the one-host rows
    res["hardware_split_recorded"] = _split(d)
    return res


def _fmt(v, spec="{:.2f}") -> str:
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
                "lockstep_separate", "lockstep_composed", "recorder_500", "live_500_separate", "recorded_lockstep_composed",
                "recorded_lockstep_composed_unpaced", "hardware_separate", "hardware_separate_recorded",
                "hardware_composed", "hardware_composed_recorded", "hardware_composed_recorded_rt",
                "hardware_split_recorded"):
        g = res.get(key, {})
        if "skipped" in g:
            lines.append(f"{key:34s} skipped: {g['skipped']}")
            continue
        cpu = ", ".join(f"{k.replace('heli_', '')} {v:.0f}" for k, v in g["cpu_pct"].items() if not math.isnan(v))
        lines.append(f"{key:34s} {_fmt(g['steps_per_s'], '{:.0f}'):>8s} {_fmt(g['fresh_pct']):>8s} "
                     f"{_fmt(g['period_ms_p50'], '{:.3f}'):>8s} {_fmt(g['period_ms_p99'], '{:.3f}'):>8s} "
                     f"{_fmt(g['period_ms_max'], '{:.3f}'):>8s} {_fmt(g['latency_ms_p50'], '{:.3f}'):>8s} "
                     f"{_fmt(g['latency_ms_p99'], '{:.3f}'):>8s}  {cpu}"
                     + ("" if g["exit_code"] == 0 else f"  (exit {g['exit_code']})"))
    for key in REPEATED:
        runs = res[key].get("fresh_pct_runs", [])
        if len(runs) > 1:
            lines.append(f"{key}: fresh % of {len(runs)} runs " + " / ".join(_fmt(v) for v in runs)
                         + " (the row is the median run)")
    for key in ("lockstep_separate", "lockstep_composed"):
        lines.append(f"{key}: {res[key]['ratio_to_real_time']:.2f} x real time")
    rt = res["dds_round_trip"]
    lines.append(f"rclpy round trip between two processes (nothing computed): p50 {_fmt(rt['rtt_us_p50'], '{:.0f}')} us, "
                 f"p99 {_fmt(rt['rtt_us_p99'], '{:.0f}')} us -> lockstep ceiling in separate processes "
                 f"1 / (1.5 RTT) = {_fmt(rt['lockstep_ceiling_steps_per_s'], '{:.0f}')} steps/s")
    ring = res["dds_ring"]
    lines.append(f"the loop's ring, three processes (JointState -> array -> array, the loop's writers, nothing computed): "
                 f"p50 {_fmt(ring['rtt_us_p50'], '{:.0f}')} us, p99 {_fmt(ring['rtt_us_p99'], '{:.0f}')} us -> "
                 f"lockstep ceiling {_fmt(ring['steps_per_s'], '{:.0f}')} steps/s")
    lines.append("")
    c = res["controllers"]
    lines.append("controller step (batch loop): " + ", ".join(
        f"{k} {v['p50_us']:.1f}/{v['p99_us']:.1f} us" for k, v in c.items() if isinstance(v, dict)) + " (p50/p99)")
    lines.append(f"30 s batch run (irlc): {c['batch_30s_wall_s']:.2f} s wall")
    r = res["recorder_500"]
    lines.append("recorder at 500 Hz, published/recorded: " + ", ".join(
        f"{t} {p}/{n}" for t, (p, n) in r["published_recorded"].items()) + f"; lost {r['lost']}")
    lv = res["live_500_separate"]
    lines.append(f"live view (heli_foxglove) at 500 Hz with one client on every channel: {lv['client']['channels']} "
                 f"channels, {lv['client']['messages']} messages, {_fmt(lv['client']['bytes_per_s'] / 1e3, '{:.0f}')} "
                 f"kB/s served, bridge {_fmt(lv['cpu_pct'].get('heli_foxglove'), '{:.1f}')} % of a core")
    for key in ("hardware_separate", "hardware_separate_recorded", "hardware_composed", "hardware_composed_recorded",
                "hardware_composed_recorded_rt", "hardware_split_recorded"):
        b = res.get(key, {}).get("budget_ms", {})
        if b:
            lines.append(f"{key} budget from the sample (p50/p99/max ms): " + ", ".join(
                f"{stage} {_fmt(b.get(stage + '_ms_p50'), '{:.3f}')}/{_fmt(b.get(stage + '_ms_p99'), '{:.3f}')}/"
                f"{_fmt(b.get(stage + '_ms_max'), '{:.3f}')}" for stage in ("published", "answered", "written")))
    if "lost" in res.get("hardware_split_recorded", {}):
        lines.append(f"hardware_split_recorded: driver | controller + quantizer + recorder across a veth pair "
                     f"(two network namespaces, subnet discovery); lost {res['hardware_split_recorded']['lost']}")
    for key in ("recorded_lockstep_composed", "recorded_lockstep_composed_unpaced"):
        r = res[key]
        lines.append(f"{key}: {r['plant_time_s']:g} s of plant time in {r['wall_s']:.1f} s wall (start to end, "
                     f"drain included), loop {_fmt(r['steps_per_s'], '{:.0f}')} steps/s, lost {r['lost']}")
    lines.append("")
    lines.append("targets:")
    for name, (value, met) in verdicts(res).items():
        lines.append(f"  {'met    ' if met else 'NOT MET'}  {name}: {value}")
    return "\n".join(lines)


if __name__ == "__main__":  # "python -m heli_bringup.bench echo ...": another process of _round_trip's ring
    if sys.argv[1:2] != ["echo"] or len(sys.argv) != 8:
        sys.exit("usage: python -m heli_bringup.bench echo SECONDS TOPIC_IN TOPIC_OUT KIND_IN KIND_OUT LOOP_WRITER "
                 "(run by heli bench)")
    _echo(float(sys.argv[2]), *sys.argv[3:7], sys.argv[7] == "1")
