"""The loop's publishers and subscriptions, with intra-process delivery when nodes are composed.

Separate processes: plain rclpy publishers and subscriptions.  Composed (all nodes in one
process, :func:`heli_nodekit.runner.run_nodes` with a bus): a loop message goes from publisher
to the subscribing callbacks of the same process as the Python object, without DDS — what
rclcpp's intra-process communication does for C++ components — and the executor's loop
delivers it (:meth:`IntraProcessBus.drain`) right after the callback that published it.
Observers in other processes (recorder, ``ros2 topic echo``, Foxglove) still get every message
over DDS: the publisher publishes whenever a subscription outside the process matches it.

In both modes a publisher with no matched subscription skips the DDS write (an unmatched
volatile message reaches nobody) and each node counts what it publishes per topic
(``published[<topic>]`` in its /diagnostics).

Limits of the composed mode: the composed nodes do not hear messages published to their loop
topics from other processes (rclpy cannot tell its own DDS echoes from them), and a message
object must not be changed by its publisher before it is delivered (every node here fills
its message once per callback, and the bus delivers before the next callback runs; threaded, the
observers' DDS copies go out after the step's write, before the next step fills the messages again).
"""

from __future__ import annotations

import time
from collections import Counter, deque

__all__ = ["IntraProcessBus", "LoopPublisher", "MatchHold", "loop_subscription", "MATCH_WAIT"]

#: s a node's first loop message waits for the readers the graph knows of to match its writers (MatchHold).
MATCH_WAIT = 5.0


class IntraProcessBus:
    """Same-process delivery of loop messages (one per composed process).

    ``threaded``: the plant publishes from a thread of its own (the driver's board loop) and drains the
    bus itself, right after publishing, so the whole read -> control -> quantize -> write chain of a step
    runs on that thread (as ros2_control's loop does); the executor never drains it.  The nodes' other
    callbacks (parameters, services, timers) stay on the executor's thread.  The copies for observers
    outside the process (DDS writes, ~30 us each, five a step) wait until the step's command is on the
    board: the loop calls :meth:`send_deferred` after its write."""

    def __init__(self, threaded: bool = False):
        self.threaded = threaded
        self._callbacks: dict[str, list] = {}
        self._publishers: Counter[str] = Counter()
        self._queue: deque = deque()
        self._deferred: deque = deque()  # (DDS publisher, message) for observers, threaded only

    def subscribers(self, topic: str) -> int:
        return len(self._callbacks.get(topic, ()))

    def publishers(self, topic: str) -> int:
        return self._publishers[topic]

    def pending(self) -> bool:
        return bool(self._queue)

    def add_publisher(self, topic: str) -> None:
        self._publishers[topic] += 1

    def subscribe(self, topic: str, callback) -> None:
        self._callbacks.setdefault(topic, []).append(callback)

    def deliver(self, topic: str, msg) -> None:
        """Queue ``msg`` for every subscribing callback (run by :meth:`drain`)."""
        for callback in self._callbacks.get(topic, ()):
            self._queue.append((callback, msg))

    def defer(self, dds_publisher, msg) -> None:
        self._deferred.append((dds_publisher, msg))

    def send_deferred(self) -> None:
        """Publish the observers' copies held back during the step (loop thread, after its write)."""
        d = self._deferred
        while d:
            pub, msg = d.popleft()
            pub.publish(msg)

    def drain(self, limit: int = 1024) -> None:
        """Run the callbacks of queued messages (and of what they publish), at most ``limit``, so
        that the executor's timers and services get their turn between lockstep steps."""
        q = self._queue
        for _ in range(limit):
            if not q:
                return
            callback, msg = q.popleft()
            callback(msg)


class _IntraSubscription:
    """What a node asks its loop subscription in composed mode (the sim's start-up check)."""

    def __init__(self, bus: IntraProcessBus, topic: str):
        self._bus, self.topic = bus, topic

    def get_publisher_count(self) -> int:
        return self._bus.publishers(self.topic)


class LoopPublisher:
    """A loop topic's publisher: DDS when something subscribes there, the bus if composed; counts
    every message into ``counter[topic]``."""

    def __init__(self, node, msg_type, topic: str, qos, counter: Counter, bus: IntraProcessBus | None = None):
        self.topic = topic
        self._dds = node.create_publisher(msg_type, topic, qos)
        self._bus = bus
        self._counter = counter
        if bus is not None:
            bus.add_publisher(topic)

    def get_subscription_count(self) -> int:
        """Matched subscriptions: over DDS plus, composed, in this process."""
        return self._dds.get_subscription_count() + (self._bus.subscribers(self.topic) if self._bus else 0)

    def unmatched(self, node) -> int:
        """Readers on this topic that the graph knows of but this writer has not matched yet (discovery
        announces a reader before every writer has matched it: what a writer publishes meanwhile is not
        that reader's, however reliable)."""
        return max(node.count_subscribers(self.topic) - self._dds.get_subscription_count(), 0)

    def publish(self, msg) -> None:
        if self._dds.get_subscription_count():
            if self._bus is not None and self._bus.threaded:
                self._bus.defer(self._dds, msg)  # after the step's write (IntraProcessBus)
            else:
                self._dds.publish(msg)
        if self._bus is not None:
            self._bus.deliver(self.topic, msg)
        self._counter[self.topic] += 1


class MatchHold:
    """Holds a node's first loop message until every reader the graph knows on its writers has matched
    them, so that the first message reaches every reader (a recorder's included).

    Discovery announces a reader before every writer has matched it, and a writer skips (or loses) what it
    publishes to a reader it has not matched (docs/design-notes.md, "First messages and matching").  The
    plant waits before its first measurement; the controller and the quantizer do not answer until ready,
    and the plant's resend of x(0) (or the driver's next sample) asks again.  A reader that never matches
    (incompatible QoS) is waited for ``wait`` s, then named in a warning.  Once ready, always ready: the
    hold is for the start only."""

    def __init__(self, node, writers, wait: float = MATCH_WAIT):
        self._node, self._writers, self._wait = node, [w for w in writers if w is not None], wait
        self._since: float | None = None
        self.passed = False
        self.held = 0  # messages held back (diagnostics)

    def ready(self) -> bool:
        if self.passed:
            return True
        unmatched = [w.topic for w in self._writers if w.unmatched(self._node)]
        now = time.monotonic()
        self._since = self._since or now
        if unmatched and now - self._since < self._wait:
            self.held += 1
            return False
        if unmatched:
            self._node.get_logger().warning(f"starting with readers on {unmatched} not matched after "
                                            f"{self._wait:g} s (incompatible QoS?): they miss the first messages")
        self.passed = True
        return True


def loop_subscription(node, msg_type, topic: str, callback, qos, bus: IntraProcessBus | None = None):
    """A subscription to a loop topic: rclpy's, or the bus's when composed."""
    if bus is None:
        return node.create_subscription(msg_type, topic, callback, qos)
    bus.subscribe(topic, callback)
    return _IntraSubscription(bus, topic)
