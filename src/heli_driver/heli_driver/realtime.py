"""Real-time settings for the board loop thread, as ros2_control's controller_manager makes them:
SCHED_FIFO priority, memory locked, CPU affinity.  Each is opt-in; one the OS refuses is one line
saying which limit to raise, and the run goes on without it.

The permissions (Linux): a ``realtime`` group with ``@realtime - rtprio 99`` and
``@realtime - memlock unlimited`` in ``/etc/security/limits.conf`` (log in again after adding the
user to the group), or run as root.
"""

from __future__ import annotations

import ctypes
import os

__all__ = ["apply_realtime", "MCL_CURRENT", "MCL_FUTURE"]

MCL_CURRENT, MCL_FUTURE = 1, 2
_LIMITS = "add the user to a 'realtime' group with '@realtime - rtprio 99' and '@realtime - memlock unlimited' " \
          "in /etc/security/limits.conf (then log in again)"


def apply_realtime(priority: int, lock_memory: bool, cpus: tuple[int, ...], log) -> list[str]:
    """Apply the settings to the calling thread (memory: the whole process); ``log(level, text)``.
    Returns what was applied, one short text each."""
    done = []
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            done.append(f"SCHED_FIFO {priority}")
        except (PermissionError, OSError) as e:
            log("warning", f"no SCHED_FIFO priority {priority} for the board loop ({e.strerror or e}): raise "
                           f"rtprio — {_LIMITS}; going on with normal scheduling")
    if lock_memory:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
            done.append("memory locked")
        else:
            err = ctypes.get_errno()
            log("warning", f"memory not locked (mlockall: {os.strerror(err)}): raise memlock — {_LIMITS}; going "
                           f"on unlocked")
    if cpus:
        try:
            os.sched_setaffinity(0, set(cpus))
            done.append(f"CPUs {','.join(map(str, cpus))}")
        except (PermissionError, OSError, ValueError) as e:
            log("warning", f"CPU affinity {list(cpus)} refused ({e}): going on with every CPU")
    if done:
        log("info", "board loop real-time settings: " + ", ".join(done))
    return done
