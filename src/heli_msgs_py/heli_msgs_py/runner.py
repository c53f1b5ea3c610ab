"""The Jazzy node idiom (STYLE.md pattern 4), shared by every node's ``main()``.

rclpy 7.1.6's ``EventsExecutor.spin()`` never runs a callback here (measured:
a 500 Hz timer fires 0 times in 4 s and SIGINT does not stop it), while
``spin_once`` works and holds 500 Hz; so the loop spins once at a time.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

__all__ = ["run_nodes", "main_for"]


def _executor(kind: str):
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def run_nodes(factories, args=None, executor: str = "events") -> int:
    """Create the nodes, spin them in one executor until shutdown or until every node that has a
    ``finished`` attribute reports it, then clean up.  Returns the exit code (a node may set
    ``exit_code``)."""
    rclpy.init(args=args)
    nodes = []
    code = 0
    try:
        nodes = [f() for f in factories]
        ex = _executor(executor)
        for n in nodes:
            ex.add_node(n)
        while rclpy.ok() and not any(getattr(n, "finished", False) for n in nodes):
            ex.spin_once(timeout_sec=0.1)
        end = time.monotonic() + 0.3  # composed: let the other nodes answer the last measurement
        while len(nodes) > 1 and rclpy.ok() and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        code = max((getattr(n, "exit_code", 0) for n in nodes), default=0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for n in reversed(nodes):
            stop = getattr(n, "on_shutdown", None)
            if stop is not None:
                stop()
            n.destroy_node()
        rclpy.try_shutdown()
    return code


def main_for(factory):
    """``main()`` for a single-node console script."""

    def main(args=None):
        sys.exit(run_nodes([factory], args=args))

    return main
