"""Other nodes' parameters, as they are now: for rules that span nodes (the voltage limits).

Each value comes from one ``get_parameters`` call once the peer's service is there, then from
every change the peer announces on ``/parameter_events`` (the standard topic).  A peer that is not
running has no values (its rules do not apply: the sim graph has no driver); a peer the node's
``expected_publishers`` names is taken as running even before its service is discovered (a loaded
machine discovers late: the limit rule must not pass for want of a value).
"""

from __future__ import annotations

import functools

from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import GetParameters
from rclpy.clock import Clock, ClockType
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import qos_profile_parameter_events

__all__ = ["PeerParams"]


class PeerParams:
    """``watch``: ``{peer node name: (parameter names)}``; :meth:`get` gives a value or ``None``."""

    def __init__(self, node, watch: dict[str, tuple[str, ...]]):
        self._node = node
        self._watch = {peer: tuple(names) for peer, names in watch.items()}
        self.values: dict[tuple[str, str], object] = {}
        self._clients = {peer: node.create_client(GetParameters, f"/{peer}/get_parameters") for peer in watch}
        self._asked: set[str] = set()
        node.create_subscription(ParameterEvent, "/parameter_events", self._on_event, qos_profile_parameter_events)
        self._timer = node.create_timer(0.2, self._fetch, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def get(self, peer: str, name: str):
        return self.values.get((peer, name))

    def running(self, peer: str) -> bool:
        """The peer's parameter services are there (it runs, whether or not its values arrived yet)."""
        return self._clients[peer].service_is_ready()

    def _fetch(self) -> None:
        for peer, client in self._clients.items():
            if peer not in self._asked and client.service_is_ready():
                self._asked.add(peer)
                names = list(self._watch[peer])
                client.call_async(GetParameters.Request(names=names)).add_done_callback(
                    functools.partial(self._on_values, peer, names))
        if len(self._asked) == len(self._clients):
            self._timer.cancel()

    def _on_values(self, peer: str, names: list[str], future) -> None:
        result = future.result()
        if result is None or len(result.values) != len(names):
            self._asked.discard(peer)  # ask again
            return
        for name, value in zip(names, result.values):
            self.values.setdefault((peer, name), parameter_value_to_python(value))  # an event may be newer

    def _on_event(self, event: ParameterEvent) -> None:
        peer = event.node.lstrip("/")
        names = self._watch.get(peer)
        if names is None:
            return
        for p in list(event.new_parameters) + list(event.changed_parameters):
            if p.name in names:
                self.values[(peer, p.name)] = parameter_value_to_python(p.value)


#: The voltage limits along the loop, in order: none may exceed one after it, so the controller's
#: saturation and anti-windup are always at a limit that the quantizer and the driver apply.
VOLTAGE_LIMITS = (("controller", "voltage_limit"), ("quantizer", "limit"), ("driver", "voltage_limit"))


class LimitChain:
    """The live rule of one node's voltage limit against the others' (``role``: a key of NODE_NAMES)."""

    def __init__(self, node, role: str):
        from heli_msgs_py.interface import NODE_NAMES

        self.chain = [(NODE_NAMES[r], p) for r, p in VOLTAGE_LIMITS]
        self.index = [r for r, _ in VOLTAGE_LIMITS].index(role)
        self.param = VOLTAGE_LIMITS[self.index][1]
        self.peers = PeerParams(node, {n: (p,) for i, (n, p) in enumerate(self.chain) if i != self.index})

    def rule(self, old: dict, new: dict) -> None:
        """Refuse a change of this node's limit that would put it above a later one or below an earlier one."""
        from heli_msgs_py.interface import parse_expected

        from .params import ParamError

        mine = new[self.param]
        if mine == old[self.param]:
            return
        try:  # the nodes of this node's graph (expected_publishers): each is running, discovered here or not yet
            expected = set(parse_expected(str(new.get("expected_publishers", ""))).values())
        except ValueError:
            expected = set()
        for i, (peer, name) in enumerate(self.chain):
            if i == self.index:
                continue
            other = self.peers.get(peer, name)
            if other is None and (peer in expected or self.peers.running(peer)):
                raise ParamError(f"{self.param}: {peer}'s {name} is not known here yet (it is being read, or "
                                 f"{peer}, expected in this graph, is not running): try again in a moment")
            if other is None:
                continue  # not running: nothing to agree with
            if i > self.index and mine > other:
                raise ParamError(f"{self.param} {mine:g} V is above {peer}'s {name} {other:g} V, which would "
                                 f"clip it: raise {peer} {name} first (heli limit V sets every limit in order)")
            if i < self.index and mine < other:
                raise ParamError(f"{self.param} {mine:g} V is below {peer}'s {name} {other:g} V, which assumes "
                                 f"it is applied: lower {peer} {name} first (heli limit V sets every limit in order)")
