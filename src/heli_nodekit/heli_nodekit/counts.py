"""Was anything lost?  The publishers' own counts against a recording's: the one home of that check.

Every node counts what it publishes per topic and reports it in /diagnostics as
``published[<topic>]`` (heli_nodekit.health), its last report on the way out marked
``final``.  :class:`PublishedCounts` collects those reports — live in the recorder, or
from the /diagnostics messages of a bag — and compares them with the messages recorded per
topic.  /diagnostics itself is compared per node (``/diagnostics <node>``: the node's
reports published against those recorded); the recorder's own reports are left out (it
reports while it records).
"""

from __future__ import annotations

from collections import Counter

from heli_msgs_py.interface import NODE_NAMES, TOPICS

__all__ = ["PublishedCounts", "missing", "FINAL_KEY"]

#: The key a node's last /diagnostics report carries (value "true").
FINAL_KEY = "final"
_DIAG = TOPICS["diagnostics"]
_PREFIX = "published["


class PublishedCounts:
    """The last reported count of every publishing node, per topic."""

    def __init__(self):
        self.last: dict[str, dict[str, int]] = {}  # node -> topic -> published
        self.statuses: Counter[str] = Counter()  # node -> reports seen
        self.final: set[str] = set()  # nodes whose last report was marked final

    def add(self, node: str, values: dict[str, str]) -> None:
        """One DiagnosticStatus of ``node`` (its key/value pairs)."""
        if node == NODE_NAMES["recorder"]:
            return
        self.statuses[node] += 1
        counts = {k[len(_PREFIX):-1]: int(v) for k, v in values.items() if k.startswith(_PREFIX) and v.isdigit()}
        if counts:
            self.last[node] = counts
        if values.get(FINAL_KEY) == "true":
            self.final.add(node)

    def add_array(self, msg) -> None:
        """Every status of a diagnostic_msgs/DiagnosticArray."""
        for st in msg.status:
            self.add(st.name, {kv.key: kv.value for kv in st.values})

    def all_final(self) -> bool:
        return bool(self.last) and set(self.last) <= self.final

    def compare(self, recorded: dict[str, int]) -> dict[str, tuple[int, int]]:
        """``{topic: (published, recorded)}`` for the recorded topics (``recorded``: every topic of the
        recording, silent ones with 0) that nodes count."""
        out: dict[str, tuple[int, int]] = {}
        for node, counts in sorted(self.last.items()):
            for topic, n in counts.items():
                if topic not in recorded:
                    continue
                if topic == _DIAG:
                    out[f"{_DIAG} {node}"] = (n, self.statuses[node])
                else:
                    out[topic] = (out.get(topic, (0, 0))[0] + n, recorded[topic])
        return out


def missing(rows: dict[str, tuple[int, int]]) -> dict[str, int]:
    """``{topic: messages published but not recorded}``, for the topics that lost any."""
    return {t: p - r for t, (p, r) in rows.items() if p > r}
