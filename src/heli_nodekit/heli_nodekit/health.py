"""Per-node health: rejected-message counters (logged with throttling) and /diagnostics."""

from __future__ import annotations

import gc
import socket
import time
from collections import Counter

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS, InvalidMessage

from .counts import FINAL_KEY
from .stats import Window

__all__ = ["Health", "Window", "HOST_KEY"]

#: The key of the host name in every node's /diagnostics (``heli nodes``: which node runs where).
HOST_KEY = "host"
_HOST = socket.gethostname()


class Health:
    """Counts rejected messages by reason and publishes a DiagnosticStatus for the node."""

    def __init__(self, node, hardware_id: str = "heli"):
        self._node = node
        self._hw = hardware_id
        self.rejected: Counter[str] = Counter()
        #: messages published per topic (nodes count their own), reported as ``published[<topic>]``
        self.published: Counter[str] = Counter()
        self._pub = node.create_publisher(DiagnosticArray, TOPICS["diagnostics"], DIAGNOSTICS_QOS)
        self._report = None
        self._pending = False
        self._answered_at = -1.0
        self.gc_ms = 0.0  # the last garbage collection's duration
        #: set on the way out (heli_nodekit.runner): the reports from then on are marked final, so a
        #: recorder knows the counts will not grow (heli_nodekit.counts)
        self.closing = False

    def periodic(self, period: float, report, clock=None, in_slack: bool = True) -> None:
        """Housekeeping every ``period`` s — ``report()``, then a garbage collection — in the loop's
        slack: while loop messages flow, right after the node has answered one (:meth:`answered`), so
        that no measurement waits for it (``in_slack=False``: on the timer, for a node whose loop runs
        on a thread of its own).  Python's automatic collection is switched off for the process: its
        own collections came every ~0.5 s at 500 Hz, whenever they fell due, and made a step late."""
        self._report = report
        gc.disable()
        self._node.create_timer(period, self._due if in_slack else self._housekeeping, clock=clock)

    def _housekeeping(self) -> None:
        self._report()
        t0 = time.perf_counter()
        gc.collect()
        self.gc_ms = (time.perf_counter() - t0) * 1e3

    def _due(self) -> None:
        if time.monotonic() - self._answered_at < 0.1:
            self._pending = True
        else:  # no loop traffic: now
            self._housekeeping()

    def answered(self) -> None:
        """The node has published its answer to a loop message."""
        self._answered_at = time.monotonic()
        if self._pending:
            self._pending = False
            self._housekeeping()

    def reject(self, topic: str, err: InvalidMessage) -> None:
        self.rejected[f"{topic}:{err.reason}"] += 1
        self._node.get_logger().warning(f"rejected a message on {topic}: {err}", throttle_duration_sec=1.0)

    def parse(self, topic: str, reader, msg):
        """``reader(msg)``, or ``None`` after counting and logging an :class:`InvalidMessage`."""
        try:
            return reader(msg)
        except InvalidMessage as e:
            self.reject(topic, e)
            return None

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def publish(self, values: dict, level: bytes | None = None, message: str = "ok") -> None:
        """Publish one status with ``values`` plus the rejection counters."""
        status = DiagnosticStatus()
        status.name = self._node.get_name()
        status.hardware_id = self._hw
        if level is None:
            level = DiagnosticStatus.WARN if self.rejected_total else DiagnosticStatus.OK
        status.level = level  # DiagnosticStatus.OK etc. are already bytes
        status.message = message if level == DiagnosticStatus.OK or message != "ok" else "rejected messages"
        kv = [KeyValue(key=k, value=_fmt(v)) for k, v in values.items()]
        kv.append(KeyValue(key="gc_ms", value=_fmt(self.gc_ms)))
        kv.append(KeyValue(key=HOST_KEY, value=_HOST))
        kv.append(KeyValue(key="rejected_total", value=str(self.rejected_total)))
        kv += [KeyValue(key=f"rejected[{k}]", value=str(n)) for k, n in sorted(self.rejected.items())]
        self.published[TOPICS["diagnostics"]] += 1  # this message included
        kv += [KeyValue(key=f"published[{k}]", value=str(n)) for k, n in sorted(self.published.items())]
        if self.closing:
            kv.append(KeyValue(key=FINAL_KEY, value="true"))
        status.values = kv
        arr = DiagnosticArray()
        arr.header.stamp = self._node.get_clock().now().to_msg()
        arr.status = [status]
        self._pub.publish(arr)


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)
