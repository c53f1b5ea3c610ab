"""The Jazzy node idiom, shared by every node's ``main()``: spin; KeyboardInterrupt or
ExternalShutdownException end it; ``finally`` destroys the nodes and shuts down.

rclpy 7.1.6's ``EventsExecutor.spin()`` runs no callback at all (a 500 Hz timer
never fires and SIGINT does not stop it; docs/graph.md "The graph: running it"), while
``spin_once`` works and holds 500 Hz; so the loop spins once at a time.

SIGINT and SIGTERM end the loop with the context still valid, so every node
can still act on the way out: ``on_exit()`` publishes a final report (the
driver writes 0 V there, every node's last /diagnostics is marked final); a node
with ``drained()`` (the recorder) keeps receiving until it has everything, for at
most its ``drain_seconds``.  Before the nodes are destroyed, every reliable publisher
waits (at most :data:`ACK_WAIT` s in all) until its readers have acknowledged what it
sent: a message not yet acknowledged when the participant goes can be lost (a
loaded fresh-clone run's composed lockstep recording lacked heli_sim's final report
after the 0.1 s the way out used to wait).
"""

from __future__ import annotations

import gc
import signal
import sys
import threading
import time

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from . import dds
from .exit_codes import Exit
from .params import ParamError

__all__ = ["run_nodes", "main_for", "StartupError", "freeze_heap"]

#: Exit code of a node that could not start (a bad start-up value, the board or its SDK missing).


#: s the way out waits, in all, for the readers to acknowledge the nodes' last messages (_wait_acked):
#: a recorder starved by a loaded machine may be seconds behind a lockstep plant; within the 5 s the
#: orchestrator gives a node between SIGTERM and SIGKILL (heli_bringup.orchestrate.plan.ChildSpec.grace).
ACK_WAIT = 4.0


def _wait_acked(nodes, budget: float = ACK_WAIT) -> None:
    """Every reliable publisher of ``nodes`` until its readers acknowledged everything, within ``budget`` s."""
    from rclpy.duration import Duration

    end = time.monotonic() + budget
    for n in nodes:
        for pub in list(n.publishers):
            left = end - time.monotonic()
            if left <= 0.0:
                return
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


class StartupError(RuntimeError):
    """A node cannot start (bad configuration, hardware missing): reported in one line, exit code 2
    (``Exit.USAGE``)."""


def freeze_heap() -> None:
    """Start-up objects leave the collector's generations (gc.freeze): every later full collection walks only
    what the loop makes, so its pauses stay short.  Called once the nodes are made, and by a node that makes its
    big objects later (the driver's configure: the board, the plant model and numba's dispatchers it imports, 123k
    objects whose full collection took 58-75 ms -- most of the HIL watchdog's 100 ms)."""
    gc.collect()
    gc.freeze()


def _executor(kind: str):
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def run_nodes(factories, args=None, executor: str = "events", bus=None) -> int:
    """Create the nodes, spin them in one executor until SIGINT/SIGTERM or until a node that has a
    ``finished`` attribute reports it, then clean up.  Returns the exit code (a node may set
    ``exit_code``).  With an :class:`~heli_nodekit.intra.IntraProcessBus` (composed nodes), the
    loop delivers the bus's messages after every executor callback."""
    dds.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop: list[int] = []
    old = {}
    if threading.current_thread() is threading.main_thread():
        old = {s: signal.signal(s, lambda signum, _f: stop.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    nodes = []
    ex = None
    code = 0
    try:
        nodes = [f() for f in factories]
        freeze_heap()
        ex = _executor(executor)
        for n in nodes:
            ex.add_node(n)
        finishing = [n for n in nodes if hasattr(n, "finished")]
        while not stop and not any(n.finished for n in finishing) and rclpy.ok():
            if bus is not None:
                bus.drain()
                ex.spin_once(timeout_sec=0.0 if bus.pending() else 0.1)
            else:
                ex.spin_once(timeout_sec=0.1)
        # composed: let the other nodes answer the last measurement; a node with ``drained()`` (the
        # recorder) keeps receiving until it says so, for at most its ``drain_seconds``
        start = time.monotonic()
        least = 0.3 if len(nodes) > 1 else 0.0
        most = max([least] + [getattr(n, "drain_seconds", 0.0) for n in nodes])
        draining = [n for n in nodes if hasattr(n, "drained")]
        while rclpy.ok() and time.monotonic() - start < most:
            if time.monotonic() - start >= least and all(n.drained() for n in draining):
                break
            if bus is not None:
                bus.drain()
            ex.spin_once(timeout_sec=0.05)
        code = max((getattr(n, "exit_code", 0) for n in nodes), default=0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (StartupError, ParamError, InvalidParameterTypeException, InvalidParameterValueException) as e:
        print(f"error: {e}", file=sys.stderr, flush=True)  # a bad start-up value or missing hardware
        code = Exit.USAGE
    finally:
        for n in nodes:
            if getattr(n, "health", None) is not None:
                n.health.closing = True  # the reports from here on are the final ones
        for n in reversed(nodes):
            on_exit = getattr(n, "on_exit", None)  # not a lifecycle's on_shutdown(state): the process's end
            if on_exit is not None:
                on_exit()
        if nodes and rclpy.ok():
            _wait_acked(nodes)  # the final reports (and the last loop messages) reach their readers
        for n in reversed(nodes):
            if ex is not None:
                ex.remove_node(n)
            n.destroy_node()
        if ex is not None:
            ex.shutdown()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    return code


def main_for(factory):
    """``main()`` for a single-node console script."""

    def main(args=None):
        sys.exit(run_nodes([factory], args=args))

    return main
