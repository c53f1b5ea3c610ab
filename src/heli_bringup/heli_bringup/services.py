"""Thin clients of the standard services, for users without the ``ros2`` CLI (the PyPI-wheel venv).

``heli param list|get|set|dump`` call ``/<node>/list_parameters``, ``get_parameters``,
``set_parameters`` and ``describe_parameters`` exactly as ``ros2 param`` does; ``heli arm|disarm`` take the
driver's lifecycle to active / inactive as ``ros2 lifecycle set`` does (heli_bringup.lifecycle_client), ``heli
reset|zero-encoders`` call its ``~/reset`` / ``~/zero_encoders`` (std_srvs/Trigger).  The node's own refusal
reasons come back unchanged.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

from heli_nodekit import dds

__all__ = ["ServiceClient", "ServiceError", "call_with_resend", "SetResult", "DRIVER_SERVICES", "graph_nodes",
           "NodeStatus",
           "StatusWatcher"]

#: ``heli <verb>`` -> the driver's service (std_srvs/Trigger) for the verbs that are not a lifecycle transition
#: (arm and disarm are: heli_bringup.lifecycle_client); the driver is heli_driver.driver_node.
DRIVER_SERVICES = {"reset": "reset", "zero-encoders": "zero_encoders"}


#: At most this many clients kept (a long-lived ServiceClient: the relay; one per node and service).
KEPT_CLIENTS = 64
#: s between resending an unanswered request.
RESEND_EVERY = 2.0


def call_with_resend(client, request, end: float, wait, every: float = RESEND_EVERY):
    """Call ``client`` and return the first answer, or None at monotonic time ``end``; ``wait()`` lets
    the callbacks run.  A request sent while discovery of the reply path is still under way can be lost
    (the client sees the service before the service sees the client), so it is sent again every ``every``
    s: only for idempotent requests (the same value set, the same service called twice is one call)."""
    futures, sent = [client.call_async(request)], time.monotonic()
    while not any(f.done() for f in futures):
        if time.monotonic() > end:
            return None
        wait()
        if time.monotonic() - sent > every:
            futures.append(client.call_async(request))
            sent = time.monotonic()
    return next(f for f in futures if f.done()).result()


class ServiceError(RuntimeError):
    """A service that did not appear or did not answer in time."""


@dataclass
class SetResult:
    name: str
    successful: bool
    reason: str


class ServiceClient:
    """A short-lived node in its own context that calls one node's services; use as a context manager."""

    def __init__(self, timeout: float = 5.0, domain: int | None = None, name: str = "heli_cli",
                 keep_clients: bool = False):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.timeout = timeout
        #: (type, service) -> client, kept between calls (the relay's: each new client has its endpoints matched)
        self._clients: dict | None = {} if keep_clients else None
        self.where = f"ROS_DOMAIN_ID {domain if domain is not None else os.environ.get('ROS_DOMAIN_ID') or 0}, " \
                     f"discovery {dds.describe(os.environ)}"
        self._ctx = rclpy.Context()
        dds.init(context=self._ctx, domain_id=domain)
        self.node = rclpy.create_node(name, context=self._ctx, start_parameter_services=False)
        self._ex = SingleThreadedExecutor(context=self._ctx)
        self._ex.add_node(self.node)

    def __enter__(self) -> "ServiceClient":
        return self

    def __exit__(self, *exc) -> None:
        import rclpy

        self._ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self._ctx)

    def spin(self, seconds: float, stop=None) -> None:
        """Run the node's callbacks for ``seconds`` (or until the event ``stop`` is set)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and not (stop is not None and stop.is_set()):
            self._ex.spin_once(timeout_sec=0.05)

    def call(self, srv_type, name: str, request):
        """Call service ``name`` and return its response (:class:`ServiceError` if it is absent or mute)."""
        kept = self._clients.get((srv_type, name)) if self._clients is not None else None
        client = kept or self.node.create_client(srv_type, name)
        try:
            end = time.monotonic() + self.timeout
            while not client.service_is_ready():
                if time.monotonic() > end:
                    raise ServiceError(f"no service {name} within {self.timeout:g} s in {self.where} (is the "
                                       f"node running there? `heli nodes` lists what runs)")
                self._ex.spin_once(timeout_sec=0.05)
            response = call_with_resend(client, request, end, lambda: self._ex.spin_once(timeout_sec=0.05))
            if response is None:
                raise ServiceError(f"no answer from {name} within {self.timeout:g} s")
            return response
        finally:
            if self._clients is None or (kept is None and len(self._clients) >= KEPT_CLIENTS):
                self.node.destroy_client(client)
            else:
                self._clients[(srv_type, name)] = client

    # -- parameters ------------------------------------------------------------------------
    def list_parameters(self, node: str) -> list[str]:
        from rcl_interfaces.srv import ListParameters

        return sorted(self.call(ListParameters, f"/{node}/list_parameters", ListParameters.Request()).result.names)

    def get_parameters(self, node: str, names: list[str]) -> dict:
        """``{name: python value}``; a name the node does not have maps to ``None``."""
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        res = self.call(GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=list(names)))
        if len(res.values) != len(names):  # rclpy answers nothing at all when one name is undeclared
            known = set(self.list_parameters(node))
            return {n: (self.get_parameters(node, [n])[n] if n in known else None) for n in names}
        return {n: parameter_value_to_python(v) for n, v in zip(names, res.values)}

    def describe(self, node: str, names: list[str]) -> dict:
        """``{name: ParameterDescriptor}``."""
        from rcl_interfaces.srv import DescribeParameters

        res = self.call(DescribeParameters, f"/{node}/describe_parameters",
                        DescribeParameters.Request(names=list(names)))
        return {n: d for n, d in zip(names, res.descriptors)}

    def set_parameter(self, node: str, name: str, text: str) -> SetResult:
        """Set ``name`` from its text (YAML, as ``ros2 param set`` reads it); an integer given for a
        double parameter is sent as a double.  The node's verdict comes back as it gave it."""
        from rcl_interfaces.msg import ParameterType
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import get_parameter_value

        value = get_parameter_value(text)
        current = self.call(GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=[name]))
        kind = current.values[0].type if current.values else ParameterType.PARAMETER_NOT_SET
        if kind == ParameterType.PARAMETER_DOUBLE and value.type == ParameterType.PARAMETER_INTEGER:
            value.type, value.double_value = ParameterType.PARAMETER_DOUBLE, float(value.integer_value)
        elif kind == ParameterType.PARAMETER_DOUBLE_ARRAY and value.type == ParameterType.PARAMETER_INTEGER_ARRAY:
            value.type, value.double_array_value = (ParameterType.PARAMETER_DOUBLE_ARRAY,
                                                    [float(v) for v in value.integer_array_value])
        return self._set(node, name, value)

    def set_value(self, node: str, name: str, value) -> SetResult:
        """Set ``name`` to a Python value already of the parameter's type (one request, no lookup)."""
        from rclpy.parameter import Parameter

        return self._set(node, name, Parameter(name, value=list(value) if isinstance(value, tuple) else value)
                         .to_parameter_msg().value)

    def _set(self, node: str, name: str, value) -> SetResult:
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters

        res = self.call(SetParameters, f"/{node}/set_parameters",
                        SetParameters.Request(parameters=[Parameter(name=name, value=value)]))
        r = res.results[0]
        return SetResult(name, r.successful, r.reason)

    def dump(self, node: str) -> dict:
        """Every parameter of ``node`` in params-file form: ``{node: {ros__parameters: {...}}}``."""
        names = self.list_parameters(node)
        values = self.get_parameters(node, names)
        return {node: {"ros__parameters": {n: values[n] for n in names}}}

    def set_voltage_limit(self, volts: float) -> list[SetResult]:
        """``heli limit V``: every voltage limit of the loop to ``volts``, in the order the nodes accept
        (lowering: controller first; raising: driver first); nodes that are not running are skipped.

        Which nodes run comes from the controller's ``expected_publishers`` (the graph definition), and
        this new node waits for each one's service (discovery takes seconds on a busy machine); each of
        them hears the others' changes on /parameter_events, so a refused round is tried again until
        the timeout (setting a value again changes nothing)."""
        from rcl_interfaces.srv import GetParameters

        from heli_msgs_py.interface import NODE_NAMES, parse_expected
        from heli_nodekit.peers import VOLTAGE_LIMITS

        everyone = [(NODE_NAMES[r], p) for r, p in VOLTAGE_LIMITS]
        clients = {n: self.node.create_client(GetParameters, f"/{n}/get_parameters") for n, _ in everyone}
        end = time.monotonic() + self.timeout
        try:
            while not clients[NODE_NAMES["controller"]].service_is_ready():
                if time.monotonic() > end:
                    raise ServiceError("no heli_controller running (is the graph up, in this ROS_DOMAIN_ID?)")
                self._ex.spin_once(timeout_sec=0.05)
            # which of the others run: the controller's expected_publishers names this graph's nodes
            text = self.get_parameters(NODE_NAMES["controller"], ["expected_publishers"])["expected_publishers"]
            graph = set(parse_expected(text or "").values()) | {NODE_NAMES["controller"]}
            chain = [(n, p) for n, p in everyone if n in graph]
            for n, _ in chain:
                while not clients[n].service_is_ready():
                    if time.monotonic() > end:
                        raise ServiceError(f"{n} does not answer (is the whole graph up?)")
                    self._ex.spin_once(timeout_sec=0.05)
            while True:
                results = self._limit_round(chain, volts)
                if all(r.successful for r in results) or time.monotonic() > end:
                    return results
                for _ in range(4):
                    self._ex.spin_once(timeout_sec=0.05)
        finally:
            for c in clients.values():
                self.node.destroy_client(c)

    def _limit_round(self, chain: list[tuple[str, str]], volts: float) -> list[SetResult]:
        """One pass over ``chain`` in the accepted order; stops at the first refusal."""
        current = self.get_parameters(chain[0][0], [chain[0][1]])[chain[0][1]]
        order = chain if current is None or volts <= current else chain[::-1]
        results = []
        for node, name in order:
            r = self.set_parameter(node, name, repr(float(volts)))
            results.append(SetResult(f"{node}.{name}", r.successful, r.reason))
            if not r.successful:
                break
        return results

    # -- the driver ------------------------------------------------------------------------
    def driver(self, verb: str, node: str = "heli_driver") -> tuple[bool, str]:
        """``heli arm|disarm|reset|zero-encoders``: (success, the driver's message).  Arm and disarm are the
        lifecycle's transitions (configure first if the driver is unconfigured); a refusal brings the reason the
        driver logged (/rosout)."""
        from std_srvs.srv import Trigger

        from .lifecycle_client import GOALS, STATE_WORDS, LogTail, drive_explained

        if verb not in GOALS:
            res = self.call(Trigger, f"/{node}/{DRIVER_SERVICES[verb]}", Trigger.Request())
            return bool(res.success), res.message
        ok, said = drive_explained(self.call, node, verb, LogTail(self.node),
                                   lambda: self._ex.spin_once(timeout_sec=0.05))
        return ok, STATE_WORDS[said] if ok else said


def graph_nodes(seconds: float, domain: int | None = None) -> list[tuple[str, str]]:
    """``[(node, host)]``: every node discovered in the domain within ``seconds``, with the host its
    /diagnostics name (heli_nodekit.health ``HOST_KEY``; "" for a node that publishes none)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS
    from heli_nodekit.health import HOST_KEY

    hosts: dict[str, str] = {}

    def on_diag(msg) -> None:
        for st in msg.status:
            for kv in st.values:
                if kv.key == HOST_KEY:
                    hosts[st.name] = kv.value

    with ServiceClient(domain=domain) as c:
        c.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], on_diag, DIAGNOSTICS_QOS)
        c.spin(seconds)
        me = c.node.get_name()
        names = sorted({ns.rstrip("/") + "/" + n if ns != "/" else n for n, ns in c.node.get_node_names_and_namespaces()
                        if n != me})
    return [(n, hosts.get(n, "")) for n in names]


@dataclass
class NodeStatus:
    """A node's latest /diagnostics status: ``level`` 0 OK, 1 WARN, 2 ERROR, 3 STALE (DiagnosticStatus)."""

    name: str
    level: int
    message: str
    values: dict[str, str]
    heard: float  # time.monotonic() when it came


class StatusWatcher:
    """Every node's latest /diagnostics status in the domain (``heli status``); use as a context manager."""

    def __init__(self, domain: int | None = None, stop=None):
        from diagnostic_msgs.msg import DiagnosticArray

        from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS

        self.stop = stop  # a threading.Event that ends any wait (heli status --watch: Ctrl-C)
        self.latest: dict[str, NodeStatus] = {}
        self._client = ServiceClient(domain=domain)
        self._client.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], self._on_diag, DIAGNOSTICS_QOS)

    def __enter__(self) -> "StatusWatcher":
        return self

    def __exit__(self, *exc) -> None:
        self._client.__exit__(*exc)

    def _on_diag(self, msg) -> None:
        now = time.monotonic()
        for st in msg.status:
            level = st.level if isinstance(st.level, int) else int.from_bytes(st.level, "little")
            self.latest[st.name] = NodeStatus(st.name, level, st.message, {kv.key: kv.value for kv in st.values}, now)

    def discovered(self) -> set[str]:
        me = self._client.node.get_name()
        return {n for n, _ns in self._client.node.get_node_names_and_namespaces() if n != me}

    def missing(self) -> set[str]:
        """The graph's nodes not heard yet: discovered ones, and once any loop node is there, the rest of the loop
        (the controller, the quantizer and a plant: the sim or the driver)."""
        from heli_msgs_py.interface import NODE_NAMES

        heard = set(self.latest)
        names = heard | self.discovered()
        if not names:
            return {"any node"}  # nothing discovered yet (a loaded machine: discovery takes a moment)
        plants = {NODE_NAMES["sim"], NODE_NAMES["driver"]}
        loop = {NODE_NAMES["controller"], NODE_NAMES["quantizer"]}
        out = (names & set(NODE_NAMES.values())) - heard
        if names & (loop | plants):
            out |= loop - heard
            if not heard & plants:
                out |= (names & plants) or {"a plant"}
        return out

    def _stopped(self) -> bool:
        return self.stop is not None and self.stop.is_set()

    #: s a watcher that has heard no node at all keeps listening (a new process's discovery of a graph on a loaded
    #: machine: a fresh-clone CI run's `heli status --watch 1` heard nothing within its 4 s)
    PATIENCE = 10.0

    def wait(self, seconds: float) -> list[NodeStatus]:
        """Listen ``seconds``, then up to ``seconds`` more for the graph's nodes not yet heard (:meth:`missing`;
        nodes report once a second, a new participant is discovered in a moment or two), and while nothing at all
        was heard up to :attr:`PATIENCE` s from the start; the statuses heard, in the graph's order (NODE_NAMES),
        others after."""
        from heli_msgs_py.interface import NODE_NAMES

        start = time.monotonic()
        self._client.spin(seconds, self.stop)
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.missing() and not self._stopped():
            self._client.spin(0.1)
        while not self.latest and time.monotonic() < start + self.PATIENCE and not self._stopped():
            self._client.spin(0.1)  # nothing at all yet: a loaded machine
        order = {n: i for i, n in enumerate(NODE_NAMES.values())}
        return sorted(self.latest.values(), key=lambda st: (order.get(st.name, len(order)), st.name))
