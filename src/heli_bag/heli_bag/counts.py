"""A bag's counts: what the nodes published against what the bag holds (heli_nodekit.counts compares)."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.serialization import deserialize_message

from heli_msgs_py.interface import TOPICS
from heli_nodekit.counts import PublishedCounts

from .storage import iter_messages, read_counts, read_info

__all__ = ["counts_of_bag", "last_statuses"]

_DIAG = TOPICS["diagnostics"]


def counts_of_bag(bag) -> dict[str, tuple[int, int]]:
    """``{topic: (published, recorded)}`` of a bag: the recorder's own count (``COUNTS_RECORD``), or for a
    bag without it the nodes' last /diagnostics reports in the bag."""
    own = read_counts(bag)
    if own is not None:
        return own
    counts = PublishedCounts()
    for _t, _l, _p, data in iter_messages(bag, [_DIAG]):
        counts.add_array(deserialize_message(data, DiagnosticArray))
    return counts.compare({t["name"]: t["count"] for t in read_info(bag).topics})


def last_statuses(bag) -> dict[str, dict[str, str]]:
    """Every node's last /diagnostics status in ``bag``: ``{node: {key: value}}``."""
    last: dict[str, dict[str, str]] = {}
    for _t, _l, _p, data in iter_messages(bag, [_DIAG]):
        for st in deserialize_message(data, DiagnosticArray).status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
    return last
