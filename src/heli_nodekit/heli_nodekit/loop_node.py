"""The skeleton the four loop nodes share (sim, driver, controller, quantizer), so that each node's module
reads as the algorithm's wiring — what it reads, what it answers, what it reports — not as plumbing."""

from __future__ import annotations

from rclpy.node import Node

from heli_msgs_py.interface import LOOP_WRITER_QOS, NODE_NAMES, TOPICS

from .guard import PublisherGuard
from .health import Health
from .intra import LoopPublisher, MatchHold, loop_subscription
from .params import LiveParams
from .peers import LimitChain

__all__ = ["LoopNode"]


class LoopNode(Node):
    """A loop node (``role``: its key in NODE_NAMES) and what every one has:

    - ``health``: /diagnostics, rejected messages and published counts (heli_nodekit.health);
    - ``guard``: who may publish the topics it reads (:meth:`watch_publishers`, heli_nodekit.guard);
    - :meth:`loop_publisher` / :meth:`loop_subscription`: loop topics, on the intra-process bus ``bus``
      when composed (heli_nodekit.intra), its publishers counted;
    - :meth:`take`: a loop message parsed (a malformed one rejected and counted), once every reader the
      graph knows has matched its publishers (MatchHold: the first answer reaches the recorder too);
    - :meth:`report_every`: :meth:`diagnostics` with the guard's values each period, once more at the end.
    """

    def __init__(self, role: str, bus=None, hardware_id: str = "heli", **kwargs):
        super().__init__(NODE_NAMES[role], **kwargs)
        self.role, self.bus = role, bus
        self.health = Health(self, hardware_id)
        self.guard: PublisherGuard | None = None
        self.live: LiveParams | None = None
        self.limit_chain: LimitChain | None = None
        self._writers: list[LoopPublisher] = []
        self._hold: MatchHold | None = None

    # -- wiring ---------------------------------------------------------------------------------
    def live_parameters(self, specs, build, limited: bool = True) -> LiveParams:
        """The node's parameters, retunable live (``build`` makes the snapshot the loop uses); ``limited``:
        its voltage limit takes part in the rule across the loop (heli_nodekit.peers.LimitChain)."""
        self.limit_chain = LimitChain(self, self.role) if limited else None
        self.live = LiveParams(self, specs, build, rule=self.limit_chain.rule if limited else None)
        return self.live

    def watch_publishers(self, expected: str) -> None:
        """Who may publish the topics this node reads (``expected_publishers``)."""
        self.guard = PublisherGuard(self, self.role, expected)

    def loop_publisher(self, msg_type, key: str, intra: bool = True) -> LoopPublisher:
        """A loop topic (a key of TOPICS) this node publishes; ``intra=False``: over DDS only, when composed too."""
        pub = LoopPublisher(self, msg_type, TOPICS[key], LOOP_WRITER_QOS, self.health.published,
                            self.bus if intra else None)
        self._writers.append(pub)
        return pub

    def loop_subscription(self, msg_type, key: str, callback, qos):
        return loop_subscription(self, msg_type, TOPICS[key], callback, qos, self.bus)

    def report_every(self, period: float = 1.0, clock=None, in_slack: bool | None = None) -> None:
        """:meth:`report` every ``period`` s, in the loop's slack (heli_nodekit.health); a threaded bus (the
        composed hardware graph) calls the loop callbacks on the board loop's thread, so there the report
        runs on this node's timer."""
        if in_slack is None:
            in_slack = not getattr(self.bus, "threaded", False)
        self.health.periodic(period, self.report, clock=clock, in_slack=in_slack)

    # -- the loop -------------------------------------------------------------------------------
    @property
    def match(self) -> MatchHold:
        if self._hold is None:
            self._hold = MatchHold(self, self._writers)
        return self._hold

    def ready(self) -> bool:
        """Every reader the graph knows has matched this node's loop publishers."""
        return self.match.ready()

    def take(self, key: str, read, msg):
        """``read(msg)`` of a message on loop topic ``key``, or None: a rejected message (counted, heli_nodekit
        .health), or any message while this node's first answer still waits for its readers."""
        if not self.ready():
            return None
        return self.health.parse(TOPICS[key], read, msg)

    # -- reports --------------------------------------------------------------------------------
    def diagnostics(self) -> dict:
        """The node's own /diagnostics values."""
        return {}

    def report(self) -> None:
        if self.guard is not None:
            self.guard.check()
        guard = self.guard.diagnostics() if self.guard is not None else {}
        self.health.publish({**guard, "held_for_readers": self.match.held, **self.diagnostics()})

    def on_exit(self) -> None:
        self.report()  # a final report with the final counts
