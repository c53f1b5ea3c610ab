"""The bench's runs: graphs through the orchestrator (real processes, real DDS), the controllers timed in the
batch loop, the recorder against the publishers' own counts, a graph split across two network namespaces."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from heli_nodekit import dds

from ..procs import stop_process
from .batch import batch_rows
from .ring import round_trip


def graph_run(duration: float, lockstep: bool, composed: bool, rate: float = 500.0, record: str | None = None,
           sets: tuple[str, ...] = (), hardware: bool = False, rt: bool = False, live: int | None = None) -> dict:
    from ..orchestrate import RunOptions, run_graph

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
           "period_ms_p50": f("period_ms_p50"), "period_ms_p99": f("period_ms_p99"),
           "period_ms_max": f("period_ms_max"),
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
    return median_of([graph_run(duration, lockstep=False, composed=composed, rate=rate) for _ in range(n)])


def median_of(runs: list[dict]) -> dict:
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
        g = graph_run(duration, lockstep=False, composed=False, live=port)
    finally:
        done.set()
        t.join(5.0)
    span = counts.get("ended_at", time.monotonic()) - counts.get("connected_at", time.monotonic())
    g["client"] = {"channels": counts["channels"], "messages": counts["messages"],
                   "bytes_per_s": counts["bytes"] / span if span > 0 else math.nan}
    return g


def _median_live(n: int, duration: float) -> dict:
    return median_of([_live(duration) for _ in range(n)])


def _controllers(duration: float) -> dict:
    from heli_control.controllers import CONTROLLERS
    from heli_control.experiment import Scenario, run

    out = {}
    for name in CONTROLLERS:  # the step as the controller node calls it: from Python (the Python loop times it)
        tr = run(name, Scenario(duration=duration), loop="python")
        us = tr.step_ns[1:] / 1000.0
        out[name] = {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99))}
    return out


def recorder_run(duration: float, lockstep: bool = False, composed: bool = False, sets: tuple[str, ...] = (),
              hardware: bool = False, rt: bool = False) -> dict:
    from heli_bag.counts import counts_of_bag

    with tempfile.TemporaryDirectory(prefix="heli-bench-") as tmp:
        bag = str(Path(tmp) / "bag")
        g = graph_run(duration, lockstep=lockstep, composed=composed, record=bag, sets=sets, hardware=hardware, rt=rt)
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

    from ..netns import VethPair, unavailable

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
            "period_ms_p50": f("period_ms_p50"), "period_ms_p99": f("period_ms_p99"),
           "period_ms_max": f("period_ms_max"),
            "latency_ms_p50": f("latency_ms_p50"), "latency_ms_p99": f("latency_ms_p99"), "cpu_pct": {},
            "budget_ms": {k: f(k) for k in sorted(sim) if k.split("_ms_")[0] in ("published", "answered", "written")},
            "lost": sum(p - r for p, r in counts.values()), "wall_s": time.monotonic() - t0}


def machine() -> dict:
    """The machine a run measured: CPUs and their model, memory, kernel, Python, the host's name."""
    import platform
    import socket

    def first(path: str, key: str) -> str:
        try:
            return next((line.split(":", 1)[1].strip() for line in open(path) if line.startswith(key)), "")
        except OSError:
            return ""

    mem_kb = first("/proc/meminfo", "MemTotal").split()
    return {"cpus": os.cpu_count(), "cpu": first("/proc/cpuinfo", "model name"), "kernel": platform.release(),
            "memory_gib": round(int(mem_kb[0]) / 2**20, 1) if mem_kb else None,
            "python": platform.python_version(), "host": socket.gethostname()}


def run_bench(quick: bool = False) -> dict:
    import datetime

    d = 4.0 if quick else 20.0
    res = {"machine": machine(), "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
           "duration_s": d, "quick": quick}
    res["controllers"] = _controllers(2.0 if quick else 10.0)
    res["batch"] = batch_rows(quick)
    res["dds_round_trip"] = round_trip(2.0 if quick else 5.0)
    res["dds_ring"] = round_trip(2.0 if quick else 5.0, hops=3, kinds=("joint_state", "array", "array"),
                                  loop_writers=True)
    for rate in (500.0, 1000.0):
        for composed in (False, True):
            key = f"realtime_{int(rate)}_{'composed' if composed else 'separate'}"
            res[key] = _median_run(REPEATS if key in REPEATED else 1, d, composed=composed, rate=rate)
    for composed in (False, True):
        key = f"lockstep_{'composed' if composed else 'separate'}"
        plant_time = d * (10.0 if composed else 3.0)  # each lockstep run lasts about d of wall time or more
        res[key] = graph_run(plant_time, lockstep=True, composed=composed)
        res[key]["plant_time_s"] = plant_time
        res[key]["ratio_to_real_time"] = res[key]["steps_per_s"] / 500.0
    res["recorder_500"] = recorder_run(d)
    res["live_500_separate"] = _median_live(REPEATS, d)  # against realtime_500_separate (also a median of 3)
    # lockstep while recording: the plant waits for the recorder (heli_sim wait_for_recorder); unpaced, the
    # loop runs ahead and the keep-all queues hold what the recorder has not written yet
    for key, sets in (("recorded_lockstep_composed", ()),
                      ("recorded_lockstep_composed_unpaced", ("heli_sim.wait_for_recorder=false",))):
        res[key] = recorder_run(d * 2.0, lockstep=True, composed=True, sets=sets)
        res[key]["plant_time_s"] = d * 2.0
    # the emulated hardware graph (armed d s), separate and composed, each without and with the recorder
    for composed in (False, True):
        shape = "composed" if composed else "separate"
        res[f"hardware_{shape}"] = graph_run(d, lockstep=False, composed=composed, hardware=True)
        key = f"hardware_{shape}_recorded"
        res[key] = median_of([recorder_run(d, composed=composed, hardware=True)
                               for _ in range(REPEATS if key in REPEATED else 1)])
    # the default hardware graph as a lab would run it: --rt (SCHED_FIFO 50 for the board loop, memory locked)
    res["hardware_composed_recorded_rt"] = recorder_run(d, composed=True, hardware=True, rt=True)
    # two PCs: the driver on one host, the rest on another (two network namespaces), beside the one-host rows
    res["hardware_split_recorded"] = _split(d)
    return res
