"""What every process the ``heli`` command starts does first: die with its parent (no ROS)."""

from __future__ import annotations

import ctypes
import signal
import subprocess

__all__ = ["die_with_parent", "stop_process"]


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
