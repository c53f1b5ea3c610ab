"""What every process the ``heli`` command starts does first: die with its parent; how it stops others, and
how it takes a stop itself (no ROS)."""

from __future__ import annotations

import ctypes
import signal
import subprocess
import threading
from contextlib import contextmanager

__all__ = ["die_with_parent", "stop_process", "stops_recorded"]


def die_with_parent(sig: int = signal.SIGTERM) -> None:
    """Get ``sig`` when the parent dies, whatever the cause (Linux PR_SET_PDEATHSIG; elsewhere nothing)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, sig)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def stop_process(proc: subprocess.Popen, sig: int = signal.SIGINT, grace: float = 30.0) -> int:
    """Stop ``proc`` as a user would (``sig``), then for good (SIGKILL) if it is still there after
    ``grace`` s; returns its exit code (reaped)."""
    if proc.poll() is None:
        try:
            proc.send_signal(sig)
            proc.wait(grace)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            proc.kill()
    return proc.wait()


@contextmanager
def stops_recorded(stops: list[int]):
    """SIGINT and SIGTERM appended to ``stops`` while inside (in the main thread; elsewhere nothing changes): the
    caller stops at its next check instead of a KeyboardInterrupt raised wherever the signal lands."""
    if threading.current_thread() is not threading.main_thread():
        yield stops
        return
    old = {s: signal.signal(s, lambda signum, _f: stops.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stops
    finally:
        for s, h in old.items():
            signal.signal(s, h)
