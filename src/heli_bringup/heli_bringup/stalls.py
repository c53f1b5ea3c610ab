"""Stalls of a loop process (``heli bench --faults``): what a GC pause, a CPU hog, a laptop's power management
or a debugger does to a running hardware graph.

The emulated hardware graph runs in separate processes with the recorder (``heli run hardware --emulated
--separate --duration D --record BAG``); at armed time ``at`` one node's process is stopped (SIGSTOP) for
``stall_s`` seconds and continued (SIGCONT).  From the bag: the stall's start (the last message of the stalled
node before the longest silence of its output), whether and why the run tripped, and the RMS of ``z1 = x1 - x_d`` (the
measured angles against the reference the controller published) over the window that starts
``WINDOW_AFTER`` s after the resume and lasts ``WINDOW_S`` s -- against the same window of a run without a
stall.  Measured, never asserted here (tests/test_stalls.py holds the acceptance).
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from .graphs import HARDWARE_GRAPH
from .procs import stop_process

__all__ = ["STALLED", "STALLS", "armed_time", "WINDOW_AFTER", "WINDOW_S", "stall_run", "fault_rows", "fault_table",
           "window_rms", "stall_start", "compare"]

#: The loop processes a stall can hit, and the stall lengths of the bench's fault rows (s).
STALLED = tuple(n.name for n in HARDWARE_GRAPH)
STALLS = (0.2, 1.0, 3.0)
#: The judged window: from this long after the resume, this long (s).
WINDOW_AFTER, WINDOW_S = 3.0, 2.0
_MODULES = {n.name: n.module for n in HARDWARE_GRAPH}
#: The loop topic each node publishes (keys of TOPICS): its silence is the stall.
_OUTPUT = {n.name: n.publishes[0] for n in HARDWARE_GRAPH}
#: The status line of an armed driver (heli_bringup.orchestrate.monitor.Monitor.line): "armed (active)  t = 6.25 s".
_ARMED = re.compile(r"(?<!DIS)armed \(active\)\s+t =\s+([0-9.]+) s")
_TRIP = re.compile(r"tripped: (.*)$")
_STALE = re.compile(r"stale ([0-9.]+) %")


def armed_time(status_line: str) -> float | None:
    """The armed time an orchestrator's status line says, or None (not armed, or not a status line)."""
    m = _ARMED.search(status_line)
    return float(m.group(1)) if m else None


def _descendants(pid: int) -> list[int]:
    """Every live process below ``pid`` (from /proc)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        children.setdefault(ppid, []).append(int(d.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _node_pid(root: int, node: str) -> int | None:
    """The process below ``root`` that runs ``node`` (by its module on the command line)."""
    want = _MODULES[node].encode()
    for pid in _descendants(root):
        try:
            if want in Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0"):
                return pid
        except OSError:
            continue
    return None


def stall_start(stamps_ns: np.ndarray, min_gap_s: float = 0.1) -> float | None:
    """Armed time (s) of the last stamp before the longest silence longer than ``min_gap_s`` (of the stalled
    node's own output)."""
    if len(stamps_ns) < 2:
        return None
    gaps = np.diff(stamps_ns)
    i = int(np.argmax(gaps))
    return float(stamps_ns[i]) * 1e-9 if gaps[i] > min_gap_s * 1e9 else None


def window_rms(stamps_ns: np.ndarray, z1: np.ndarray, start: float, length: float) -> tuple[float, float]:
    """RMS of each column of ``z1`` over the steps with stamps in ``[start, start + length)`` s (NaN if none)."""
    t = stamps_ns * 1e-9
    sel = (t >= start) & (t < start + length)
    if not np.any(sel):
        return math.nan, math.nan
    return tuple(float(v) for v in np.sqrt(np.mean(z1[sel] ** 2, axis=0)))


def _tracking(bag: Path) -> tuple[np.ndarray, np.ndarray]:
    """The answered steps' stamps and ``z1`` (measured angles minus the reference the controller published)."""
    from .from_messages import answered_steps

    stamps, y, _u, ref = answered_steps(bag)
    keep = np.array([s in ref for s in stamps], dtype=bool)
    stamps, y = stamps[keep], y[keep]
    xd = np.array([ref[s] for s in stamps]).reshape(len(stamps), 2)
    return stamps, y[:, :2] - xd


def stall_run(node: str | None, stall_s: float, at: float = 6.0, duration: float = 14.0,
              sets: tuple[str, ...] = (), env: dict | None = None, keep: str | None = None,
              track: bool = False) -> dict:
    """One emulated separate hardware run, ``node`` stopped for ``stall_s`` s at armed time ``at`` (None: no
    stall); its figures (see the module's docstring).  ``keep``: write the bag there instead of a temporary one;
    ``track``: the answered steps' stamps and z1 too (``"track"``, for other windows)."""
    if node is not None and node not in STALLED:
        raise ValueError(f"no loop process {node!r}: one of {', '.join(STALLED)}")
    with tempfile.TemporaryDirectory(prefix="heli-stall-") as tmp:
        bag = Path(keep) if keep else Path(tmp) / "bag"
        argv = [sys.executable, "-m", "heli_bringup", "run", "hardware", "--emulated", "--separate",
                "--duration", f"{duration:g}", "--record", str(bag)]
        for s in sets:
            argv += ["--set", s]
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                env={**os.environ, **(env or {})}, start_new_session=True)
        lines: list[str] = []
        armed_at: list[float] = []  # (wall time) - (armed time) from the status lines

        def pump():
            for line in proc.stdout:
                lines.append(line.rstrip("\n"))
                t = armed_time(line)
                if t is not None:
                    armed_at.append(time.monotonic() - t)

        reader = threading.Thread(target=pump, daemon=True)
        reader.start()
        stopped = None
        try:
            if node is not None:
                stopped = _stall(proc, node, stall_s, at, armed_at, duration)
            code = proc.wait(duration * 10 + 180)
        except subprocess.TimeoutExpired:
            code = stop_process(proc, signal.SIGINT, grace=30.0)
        finally:
            if stopped is not None:  # never leave a process stopped
                try:
                    os.kill(stopped, signal.SIGCONT)
                except ProcessLookupError:
                    pass
            if proc.poll() is None:
                stop_process(proc, signal.SIGINT, grace=30.0)
        reader.join(10.0)
        trips = [m.group(1) for m in map(_TRIP.search, lines) if m]
        out = {"node": node, "stall_s": stall_s if node else 0.0, "at_s": at, "exit_code": code,
               "tripped": trips[0] if trips else "", "stale_pct": _stale(lines),
               "stalled": stopped is not None}  # False: the run ended (a start-up trip) before the stall
        try:
            stamps, z1 = _tracking(bag)
        except Exception as e:  # noqa: BLE001 -- no bag is a figure too: the run failed before it recorded
            out["error"] = f"{type(e).__name__}: {e}"
            return out
        start = None
        if node is not None:
            from .from_messages import loop_stamps

            start = stall_start(loop_stamps(bag)[_OUTPUT[node]])
        out["stall_start_s"] = start
        begin = (start if start is not None else at) + (stall_s if node else 0.0) + WINDOW_AFTER
        out["window_s"] = [begin, begin + WINDOW_S]
        out["rms_z1"] = list(window_rms(stamps, z1, begin, WINDOW_S))
        out["answered_until_s"] = float(stamps[-1]) * 1e-9 if len(stamps) else 0.0
        out["tail"] = lines[-5:]
        if track:
            out["track"] = (stamps, z1)
        return out


def _stall(proc, node: str, stall_s: float, at: float, armed_at: list[float], duration: float) -> int | None:
    """Wait for armed time ``at``, then SIGSTOP ``node`` for ``stall_s`` s; its pid (None: it never came)."""
    deadline = time.monotonic() + 120.0 + duration
    while not armed_at and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    if not armed_at:
        return None
    time.sleep(max(0.0, armed_at[0] + at - time.monotonic()))
    pid = _node_pid(proc.pid, node)
    if pid is None or proc.poll() is not None:
        return None
    os.kill(pid, signal.SIGSTOP)
    time.sleep(stall_s)
    os.kill(pid, signal.SIGCONT)
    return pid


def _stale(lines: list[str]) -> float:
    found = [float(m.group(1)) for m in map(_STALE.search, lines) if m]
    return found[-1] if found else math.nan


#: s the unstalled run lasts beyond the longest stalled one (its windows must all be there).
UNSTALLED_EXTRA = 1.0


def fault_rows(stalls=STALLS, nodes=STALLED, duration: float = 14.0, at: float = 6.0) -> dict:
    """The bench's fault rows: an unstalled run (again, up to three times, if it tripped: its start-up transient
    on a loaded machine), then every node stalled for each length."""
    for _ in range(3):
        base = stall_run(None, 0.0, at=at, duration=duration + max(stalls) + UNSTALLED_EXTRA, track=True)
        if not base["tripped"]:
            break
    track = base.pop("track", None)
    res = {"baseline": base}
    for node in nodes:
        for s in stalls:
            r = res[f"{node}_{s:g}s"] = stall_run(node, s, at=at, duration=duration + s, track=True)
            compare(r, track)
    return res


def compare(r: dict, unstalled) -> None:
    """Add to a stalled run ``r`` (with its ``track``) the unstalled run's RMS |z1| over the same window
    (``unstalled_rms_z1``) and the larger of the two axes' ratios (``ratio``)."""
    r.pop("track", None)
    if unstalled is None or "window_s" not in r:
        return
    base = window_rms(unstalled[0], unstalled[1], r["window_s"][0], WINDOW_S)
    r["unstalled_rms_z1"] = list(base)
    r["ratio"] = max(r["rms_z1"][i] / base[i] if base[i] > 0 else math.nan for i in range(2))


def fault_table(res: dict) -> str:
    base = res["baseline"]
    lines = [f"faults: the emulated separate hardware graph + recorder, one process stopped at armed t = "
             f"{base['at_s']:g} s; RMS |z1| over {WINDOW_S:g} s from {WINDOW_AFTER:g} s after the resume "
             f"(pitch / yaw, rad)", "",
             f"{'stalled':<16s} {'for s':>5s} {'tripped':<44s} {'RMS |z1|':>22s} {'x unstalled':>12s} {'stale %':>8s}"]
    for r in res.values():
        rms = r.get("rms_z1", [math.nan, math.nan])
        trip = (r["tripped"] or "no")[:44]
        lines.append(f"{(r['node'] or 'none'):<16s} {r['stall_s']:5.1f} {trip:<44s} "
                     f"{rms[0]:10.5f} / {rms[1]:8.5f} {r.get('ratio', math.nan):12.2f} {r['stale_pct']:8.2f}")
    return "\n".join(lines)
