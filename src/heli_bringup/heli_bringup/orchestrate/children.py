"""A child process of the run: started from its planned spec, its output pumped with its name, its CPU
and memory sampled from /proc, stopped with SIGTERM then SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..procs import die_with_parent, stop_process
from .plan import ChildSpec

__all__ = ["Child", "ProcStats"]


def _die_with_parent() -> None:
    """Child pre-exec: get SIGTERM if the orchestrator dies, whatever the cause."""
    die_with_parent()
    os.setpgrp()  # Ctrl-C in the terminal reaches only the orchestrator, which stops the nodes in order


@dataclass
class ProcStats:
    """A process's CPU time and resident memory, sampled from /proc (the last figures of its life kept)."""

    started_at: float = 0.0
    cpu_s: float = 0.0  # CPU time (user + system) at the last sample, s
    wall_s: float = 0.0  # wall time since start at that sample, s
    cpu_up: tuple[float, float] = (0.0, 0.0)  # (cpu_s, wall_s) when the graph was up
    rss_mb: float = float("nan")  # resident memory at the last sample, MiB
    rss_up_mb: float = float("nan")  # ... when the graph was up
    rss_timeline: list[tuple[float, float]] = field(default_factory=list)  # (wall s since start, MiB), every 10 s

    def sample(self, pid: int) -> None:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
        except (OSError, IndexError, ValueError):
            return
        if pages == 0:
            return  # exited, not yet reaped (a zombie has no memory): keep the last figures of its life
        ticks = os.sysconf("SC_CLK_TCK")
        self.cpu_s = (int(fields[11]) + int(fields[12])) / ticks  # utime, stime
        self.wall_s = time.monotonic() - self.started_at
        self.rss_mb = pages * os.sysconf("SC_PAGE_SIZE") / 2**20
        if not self.rss_timeline or self.wall_s - self.rss_timeline[-1][0] >= 10.0:
            self.rss_timeline.append((self.wall_s, self.rss_mb))

    def mark_up(self) -> None:
        """The graph is up: CPU and memory from here on are the run's."""
        self.cpu_up = (self.cpu_s, self.wall_s)
        self.rss_up_mb = self.rss_mb

    def cpu_fraction(self) -> float:
        """CPU used since the graph was up, as a fraction of one core."""
        wall = self.wall_s - self.cpu_up[1]
        return (self.cpu_s - self.cpu_up[0]) / wall if wall > 0 else float("nan")


class Child:
    """One process of the run (``spec``); ``proc`` is None until :meth:`start`."""

    def __init__(self, spec: ChildSpec):
        self.spec = spec
        self.proc: subprocess.Popen | None = None
        self.stats = ProcStats()
        self._reader: threading.Thread | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def nodes(self) -> tuple[str, ...]:
        return self.spec.nodes

    def start(self, env, argv: list[str] | None = None) -> None:
        """Write the spec's files, then start ``argv`` (default: the spec's)."""
        for path, text in self.spec.files:
            path.write_text(text)
        self.stats.started_at = time.monotonic()
        self.proc = subprocess.Popen(argv or list(self.spec.argv), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     env=env, preexec_fn=_die_with_parent, text=True, bufsize=1)
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()

    def exited(self) -> int | None:
        """The exit code once the process has ended (it is sampled while it runs), else None."""
        rc = self.proc.poll()
        if rc is None:
            self.stats.sample(self.proc.pid)
        return rc

    def _pump(self) -> None:
        for line in self.proc.stdout:
            sys.stdout.write(f"[{self.name}] {line}" if line.endswith("\n") else f"[{self.name}] {line}\n")
            sys.stdout.flush()

    def stop(self) -> int | None:
        """SIGTERM, then SIGKILL after the spec's grace; returns the exit code.  A running node takes
        SIGTERM as Ctrl-C (it stops cleanly: heli_nodekit.runner); one still importing dies of it quietly."""
        if self.proc is None:
            return None
        code = stop_process(self.proc, signal.SIGTERM, self.spec.grace)
        if self._reader is not None:
            self._reader.join(timeout=2.0)
        for path, _text in self.spec.files:
            path.unlink(missing_ok=True)
        return code
