"""Expected publishers only: who publishes on the loop topics a node listens to, against who should.

A lab network carries other graphs and hand-typed ``ros2 topic pub``.  rclpy's EventsExecutor
cannot tell which publisher sent a message (no message info), so the check is on the graph: every
publisher of a guarded topic whose node is not the one the graph definition names is foreign —
counted, logged once, reported in /diagnostics; the driver also refuses to arm and trips on it.
Subscribers (the recorder, ``ros2 topic echo``, Foxglove) never count.  A publisher whose node is
not discovered yet (``_NODE_NAME_UNKNOWN_``) is foreign only if it stays unknown for ``settle`` s.
"""

from __future__ import annotations

import time

from heli_msgs_py.interface import GUARDED_TOPICS, TOPICS, parse_expected

__all__ = ["PublisherGuard", "UNKNOWN"]

UNKNOWN = "_NODE_NAME_UNKNOWN_"


class PublisherGuard:
    """Checks ``node``'s guarded topics (by its key in NODE_NAMES) against ``expected`` (the
    ``expected_publishers`` parameter text)."""

    def __init__(self, node, role: str, expected: str, settle: float = 2.0):
        self._node = node
        self.expected = parse_expected(expected)
        self.topics = tuple(TOPICS[t] for t in GUARDED_TOPICS[role])
        self.settle = settle
        self.foreign: list[tuple[str, str]] = []  # (topic, node) found by the last check
        self.seen: set[tuple[str, str]] = set()  # every (topic, node) ever found
        self._unknown_since: dict[bytes, float] = {}

    def check(self) -> list[tuple[str, str]]:
        """The foreign publishers now, as ``(topic, node)``; new ones are logged once."""
        now = time.monotonic()
        found, unknown = [], {}
        for topic in self.topics:
            want = self.expected.get(topic)
            infos = self._node.get_publishers_info_by_topic(topic)
            same = [i for i in infos if i.node_namespace == "/" and i.node_name == want]
            if len(same) > 1:  # two nodes of that name: another graph's copy (ROS 2 does not forbid it)
                found.append((topic, f"{len(same)} nodes named {want}"))
            for info in infos:
                name = info.node_name
                if name.startswith(UNKNOWN):
                    gid = bytes(info.endpoint_gid)
                    unknown[gid] = self._unknown_since.get(gid, now)
                    if now - unknown[gid] < self.settle:
                        continue
                    name = UNKNOWN
                full = info.node_namespace.rstrip("/") + "/" + name
                if want is None or full != "/" + want:
                    found.append((topic, full.lstrip("/") if info.node_namespace == "/" else full))
        self._unknown_since = unknown
        for item in found:
            if item not in self.seen:
                self.seen.add(item)
                self._node.get_logger().error(
                    f"foreign publisher on {item[0]}: node {item[1]!r} (the graph expects "
                    f"{self.expected.get(item[0], 'no publisher')!r}); another graph in this ROS_DOMAIN_ID, "
                    f"or a stray ros2 topic pub?")
        self.foreign = found
        return found

    def describe(self) -> str:
        return ", ".join(f"{n} on {t}" for t, n in self.foreign)

    def diagnostics(self) -> dict:
        return {"foreign_publishers": self.describe() or "-", "foreign_publishers_seen": len(self.seen)}


def loop_reader_spec(default: str = "reliable"):
    """The ``loop_reader`` parameter of a loop node: its loop subscriptions' QoS (interface.LOOP_READERS); the
    driver, which runs in real time only, defaults to best_effort."""
    from heli_msgs_py.interface import LOOP_READERS

    from .params import ParamSpec

    return ParamSpec("loop_reader", default, "QoS of the loop subscriptions: reliable (lockstep needs every "
                     "message) or best_effort (real time on a rig: no wait for lost samples after a stall)",
                     choices=tuple(LOOP_READERS), read_only=True)


def expected_spec(plant: str = "sim"):
    """The ``expected_publishers`` parameter of a loop node; by default the loop of LOOP_PUBLISHERS
    with ``plant`` (a key of NODE_NAMES: sim or driver) publishing the measurements."""
    from heli_msgs_py.interface import LOOP_PUBLISHERS, expected_text

    from .params import ParamSpec

    return ParamSpec("expected_publishers", expected_text({**LOOP_PUBLISHERS, "joint_states": plant}),
                     "who may publish each loop topic (/topic=node,...): any other publisher is foreign "
                     "(counted, in /diagnostics; the driver will not arm and trips)", read_only=True)
