"""heli_foxglove: the running graph on Foxglove's WebSocket protocol (``foxglove-sdk``), for a live view.

Its own process, like the recorder; it only subscribes and calls the nodes' standard parameter services,
so it never publishes on a loop topic (heli_nodekit.guard sees nothing foreign).

- **Channels**: every graph topic (``interface.TOPICS``) that has a publisher is advertised as a channel
  with ``cdr`` message encoding and a ``ros2msg`` schema -- the definition text the recorder writes
  (``bag.message_definition``: one home).  A topic is subscribed (raw: the CDR bytes are forwarded
  untouched) only while a client subscribes to its channel, and, as in the recorder, the subscriptions
  belong to a node no executor spins: a timer takes what they hold every ``take_period`` s.
- **Parameters**: the nodes of ``parameter_nodes`` answer ListParameters / GetParameters every
  ``parameter_refresh`` s; their values are offered as ``<node>.<name>`` (e.g. ``heli_controller.k1``).
  A node that does not answer within ``parameter_timeout`` is left out until it answers again (one
  stalled node never blocks the others' panel).  ``setParameters`` goes to the node's SetParameters
  service; a refused value keeps the old one, and the node's reason goes to the clients as a status
  message.  Values changed since the last refresh are published to subscribed clients.  The driver's
  lifecycle state is offered as ``heli_driver.lifecycle_state`` (its GetState, asked with each refresh) and
  never set from here: arming a spinning machine is ``heli arm`` (or ``ros2 lifecycle set``), a deliberate act
  at the rig, not a click in a browser tab (:data:`NOT_FROM_HERE`; this node has no ChangeState client).
- **Time**: in lockstep (``/clock`` published) the plant time is broadcast and is the log time of every
  forwarded message; in real time the log time is the receive time.
- **Connection graph**: which node publishes and subscribes each graph topic, refreshed with the
  parameters.
- **3D** (``heli_foxglove.three_d``, ``heli_foxglove.scene``): the Aero 2 in Foxglove's 3D panel on two channels
  of Foxglove's own schemas, ``/heli/3d/transforms`` (FrameTransforms) and ``/heli/3d/scene`` (SceneUpdate), from
  the measurements, the reference and the quantized volts this node reads anyway (subscribed while a client
  watches a 3D channel): at most ``pose_rate`` transforms and ``scene_rate`` scenes a second, the newest sample.
  The bounds are heli_controller's ``kc`` (its parameters, as the panel shows them), else ``constraint_bounds``
  (heli replay passes the bag's).

Binds 127.0.0.1 unless ``host`` says otherwise (``heli run --live-host``).  A slow client is the SDK's:
each client has a bounded queue (``backlog`` messages), beyond which its messages are dropped.  The SDK
says so in its log ("outbox for client ... full", once per episode) but does not count the messages it
drops: /diagnostics has ``slow_client_events``, the number of those reports.  The SDK's log goes to this
node's ROS log.
"""

from __future__ import annotations

import logging
import threading
import time

import foxglove
from foxglove.websocket import Capability, ConnectionGraph, StatusLevel
from lifecycle_msgs.srv import GetState
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python

from heli_msgs_py import aero2_geometry
from heli_msgs_py.interface import LIVE_QOS, NODE_NAMES, RECORD_QOS, TOPICS, leading_stamp
from heli_msgs_py.schema import message_definition
from heli_nodekit.health import Health
from heli_nodekit.observer import RawReader, fetch_parameters, parameter_clients
from heli_nodekit.params import ParamSpec, declare
from heli_nodekit.runner import main_for

from .three_d import INPUTS as THREE_D_INPUTS
from .three_d import ThreeD

__all__ = ["LiveNode", "live_specs", "main", "to_ros_value"]

_GRAPH_NODES = ",".join(NODE_NAMES[k] for k in ("sim", "driver", "controller", "quantizer"))
#: Parameters the live view shows but does not set, with the reason it gives.
#: The driver's lifecycle state, as the panel shows it.
STATE_PARAMETER = "lifecycle_state"
NOT_FROM_HERE = {(NODE_NAMES["driver"], STATE_PARAMETER): "the driver is armed and disarmed at the rig (heli arm | "
                                                          "disarm, ros2 lifecycle set heli_driver ...), not from the "
                                                          "live view"}


def live_specs() -> list[ParamSpec]:
    return [
        ParamSpec("host", "127.0.0.1", "address to serve on (0.0.0.0: every interface, the lab network)",
                  read_only=True),
        ParamSpec("port", 8765, "WebSocket port (0: any free one)", lo=0, hi=65535, read_only=True),
        ParamSpec("parameter_nodes", _GRAPH_NODES, "comma-separated nodes whose parameters are offered",
                  read_only=True),
        ParamSpec("parameter_refresh", 2.0, "ask the nodes for their parameters every this many s", lo=0.1,
                  hi=60.0, read_only=True),
        ParamSpec("parameter_timeout", 1.0, "a node that does not answer within this many s is left out", lo=0.05,
                  hi=30.0, read_only=True),
        ParamSpec("take_period", 0.02, "forward what the subscriptions hold every this many s", lo=0.001, hi=0.5,
                  read_only=True),
        ParamSpec("backlog", 1024, "messages queued per client before its oldest are dropped", lo=16, hi=1 << 20,
                  read_only=True),
        ParamSpec("pose_rate", 50.0, "3D: at most this many transforms a second (the newest sample), Hz", lo=1.0,
                  hi=200.0, read_only=True),
        ParamSpec("scene_rate", 5.0, "3D: at most this many scenes (colours, bounds) a second, Hz", lo=0.2,
                  hi=50.0, read_only=True),
        ParamSpec("bound_warning", aero2_geometry.BOUND_WARNING, "3D: a bound turns red when the body is within "
                  "this fraction of Kc of it", lo=0.0, hi=1.0, read_only=True),
        ParamSpec("constraint_bounds", [0.0, 0.0], "3D: the +-Kc drawn while no heli_controller answers (heli "
                  "replay passes the bag's), rad; 0: none", lo=0.0, hi=3.2, read_only=True),
        ParamSpec("voltage_scale", 0.0, "3D: the volts of a fully coloured rotor while no heli_controller answers "
                  "(heli replay passes the bag's voltage_limit); 0: the largest seen", lo=0.0, hi=100.0,
                  read_only=True),
    ]


def to_ros_value(value, ros_type: Parameter.Type):
    """A Foxglove parameter value (JSON: ints for whole numbers) as the ROS type the node declared."""
    if ros_type == Parameter.Type.DOUBLE and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if ros_type == Parameter.Type.DOUBLE_ARRAY and isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return list(value) if isinstance(value, tuple) else value


def _foxglove_parameter(name: str, value) -> foxglove.Parameter:
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, float) for v in value):
        return foxglove.Parameter(name, value=[float(v) for v in value], type=foxglove.ParameterType.Float64Array)
    return foxglove.Parameter(name, value=list(value) if isinstance(value, tuple) else value)


class _Listener(foxglove.ServerListener):
    """The SDK's callbacks (on its own thread): parameters from the node's cache, sets through ROS."""

    def __init__(self, live: "LiveNode"):
        self._live = live

    def on_get_parameters(self, client, param_names, request_id=None):
        return self._live.parameters(param_names)

    def on_set_parameters(self, client, parameters, request_id=None):
        return self._live.set_parameters(parameters)


class _SdkLog(logging.Handler):
    """The SDK's Python log records into the node's ROS log; counts its slow-client reports."""

    SLOW = "foxglove.websocket.connected_client.send_lossy"

    def __init__(self, node):
        super().__init__()
        self._node = node
        self.slow_client_events = 0

    def emit(self, record: logging.LogRecord) -> None:
        text = f"{record.name}: {record.getMessage()}"
        if record.name == self.SLOW:
            self.slow_client_events += 1
            self._node.get_logger().warning(f"{text} (a client that does not read: its messages are dropped)")
        elif record.levelno >= logging.WARNING:
            self._node.get_logger().warning(text)
        else:
            self._node.get_logger().info(text)


def _route_sdk_log(node) -> _SdkLog:
    handler = _SdkLog(node)
    sdk = logging.getLogger("foxglove")
    sdk.addHandler(handler)
    sdk.propagate = False
    foxglove.set_log_level("INFO")  # first call only (one server per process)
    return handler


class LiveNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAMES["live"], **kwargs)
        p = declare(self, live_specs())
        self.health = Health(self)
        self._nodes = [n.strip() for n in p["parameter_nodes"].split(",") if n.strip()]
        self._timeout = p["parameter_timeout"]
        # parameters: node -> {name: (value, ros type)}, replaced whole by each answer (SDK thread reads it)
        self._params: dict[str, dict[str, tuple[object, Parameter.Type]]] = {}
        self._asking: dict[str, float] = {}  # node -> when its refresh was asked
        self._param_services = {n: (*parameter_clients(self, n),
                                    self.create_client(SetParameters, f"/{n}/set_parameters")) for n in self._nodes}
        self._state_client = self.create_client(GetState, f"/{NODE_NAMES['driver']}/get_state")  # read only
        self.driver_state = ""  # the driver's lifecycle state, last answered
        self._lock = threading.Lock()
        self.left_out: set[str] = set()  # nodes that did not answer in time
        self.forwarded = 0
        self.sets = self.refused = 0
        # channels and their subscriptions (on a node no executor spins: _take reads them)
        self._reader = RawReader(self, f"{NODE_NAMES['live']}_reader")
        self._channels: dict[str, foxglove.Channel] = {}
        self._types: dict[str, str] = {}
        self._subs = self._reader.subs  # topic -> subscription (/clock's from the start in lockstep)
        self._sim_ns: int | None = None
        self._sdk_log = _route_sdk_log(self)
        self.three_d = ThreeD(p["pose_rate"], p["scene_rate"], p["bound_warning"])
        self._fallback = {"kc": tuple(p["constraint_bounds"]), "voltage_limit": p["voltage_scale"]}
        self.server = foxglove.start_server(
            name="heli", host=p["host"], port=p["port"], server_listener=_Listener(self),
            capabilities=[Capability.Parameters, Capability.Time, Capability.ConnectionGraph],
            supported_encodings=["cdr"], message_backlog_size=p["backlog"])
        self.host, self.port = p["host"], self.server.port
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["take_period"], self._take, clock=wall)
        self.create_timer(p["parameter_refresh"], self._refresh, clock=wall)
        self.create_timer(0.5, self._discover, clock=wall)
        self.health.periodic(1.0, self._diagnostics, clock=wall)
        self.get_logger().info(f"serving ws://{self.host}:{self.port} (Foxglove: Open connection -> "
                               f"Foxglove WebSocket)")

    # -- channels ---------------------------------------------------------------------------------
    def _discover(self) -> None:
        """A channel for each graph topic that has a publisher; subscribed while a client watches it."""
        graph = dict(self.get_topic_names_and_types())
        for topic in TOPICS.values():
            if topic in self._channels or topic not in graph or not self.count_publishers(topic):
                continue
            type_name = graph[topic][0]
            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=message_definition(type_name).encode())
            self._channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
            self._types[topic] = type_name
        clock = TOPICS["clock"]
        if clock not in self._subs and clock in self._channels:  # lockstep: the plant's time
            self._reader.subscribe(clock, "rosgraph_msgs/msg/Clock", RECORD_QOS)
        three_d = self.three_d.watched()
        for topic, ch in self._channels.items():
            watched = ch.has_sinks() or (three_d and topic in THREE_D_INPUTS)
            if topic == clock:
                continue
            if watched and topic not in self._subs:
                self._reader.subscribe(topic, self._types[topic], _qos_for(topic))
            elif not watched and topic in self._subs:
                self._reader.unsubscribe(topic)
        self._publish_graph(graph)

    def _take(self) -> None:
        """Forward what the subscriptions hold in receive order; in lockstep a message's log time is the
        plant time of the last /clock received before it (as the recorder stamps it)."""
        clock = TOPICS["clock"]
        for received_ns, _source_ns, topic, data in self._reader.take():
            if topic == clock:
                ns = leading_stamp(data)
                self._sim_ns = self._sim_ns if ns is None else ns
                if not self._channels[clock].has_sinks():
                    continue
            log_time = self._sim_ns if self._sim_ns is not None else received_ns
            self.three_d.offer(topic, data)
            if self._channels[topic].has_sinks():  # (a 3D input is read while only the 3D channels are watched)
                self._channels[topic].log(data, log_time=log_time)
                self.forwarded += 1
        if clock in self._subs and self._sim_ns is not None:
            self.server.broadcast_time(self._sim_ns)
        self.three_d.publish(time.monotonic(), self._sim_ns if self._sim_ns is not None else time.time_ns(),
                             self._scene_facts)

    def _scene_facts(self) -> tuple:
        """(kc, voltage limit) for the 3D scene: heli_controller's as its parameters last answered, else this
        node's fallbacks (None: not known)."""
        with self._lock:
            ctl = self._params.get(NODE_NAMES["controller"], {})
            kc, limit = ctl.get("kc", (None,))[0], ctl.get("voltage_limit", (None,))[0]
        kc = tuple(kc) if kc is not None else self._fallback["kc"]
        limit = limit if limit is not None else self._fallback["voltage_limit"]
        return (kc if kc and min(kc) > 0 else None), (limit or None)

    def _publish_graph(self, graph: dict) -> None:
        g = ConnectionGraph()
        for topic in TOPICS.values():
            if topic not in graph:
                continue
            pubs = sorted({i.node_name for i in self.get_publishers_info_by_topic(topic)})
            readers = {i.node_name for i in self.get_subscriptions_info_by_topic(topic)}
            subs = sorted(readers - {f"{NODE_NAMES['live']}_reader"})
            g.set_published_topic(topic, pubs)
            g.set_subscribed_topic(topic, subs)
        self.server.publish_connection_graph(g)

    # -- parameters (refresh on the executor's thread; get and set on the SDK's) ------------------
    def _refresh(self) -> None:
        now = time.monotonic()
        if self._state_client.service_is_ready():
            self._state_client.call_async(GetState.Request()).add_done_callback(self._on_state)
        for node, (lister, getter, _setter) in self._param_services.items():
            asked = self._asking.get(node)
            if not lister.service_is_ready():  # not (or no longer) in the graph: nothing to offer, quietly
                self._asking.pop(node, None)
                with self._lock:
                    self._params.pop(node, None)
                continue
            if asked is not None and now - asked > max(5.0 * self._timeout, 10.0):
                asked = None  # the request itself may be lost (a restarted node): ask again
            if asked is not None:
                if now - asked > self._timeout and node not in self.left_out:
                    self.left_out.add(node)  # stalled: leave its parameters out until it answers
                    with self._lock:
                        self._params.pop(node, None)
                    self.get_logger().warning(f"{node} did not answer for its parameters within "
                                              f"{self._timeout:g} s: left out until it does")
                continue
            self._asking[node] = now
            fetch_parameters(lister, getter, lambda names, values, node=node: self._on_values(node, names, values))

    def _on_state(self, future) -> None:
        label = future.result().current_state.label
        driver, changed = NODE_NAMES["driver"], label != self.driver_state
        self.driver_state = label
        with self._lock:
            if driver in self._params:
                self._params[driver][STATE_PARAMETER] = (label, Parameter.Type.STRING)
        if changed:
            self.server.publish_parameter_values([_foxglove_parameter(f"{driver}.{STATE_PARAMETER}", label)])

    def _on_values(self, node, names, values) -> None:
        table = {n: (parameter_value_to_python(v), Parameter.Type(v.type)) for n, v in zip(names, values)}
        if node == NODE_NAMES["driver"] and self.driver_state:
            table[STATE_PARAMETER] = (self.driver_state, Parameter.Type.STRING)
        with self._lock:
            old = self._params.get(node, {})
            self._params[node] = table
        self._asking.pop(node, None)
        if node in self.left_out:
            self.left_out.discard(node)
            self.get_logger().info(f"{node} answers again: its parameters are back")
        changed = [_foxglove_parameter(f"{node}.{n}", v) for n, (v, _t) in table.items()
                   if n in old and old[n][0] != v]
        if changed:
            self.server.publish_parameter_values(changed)

    def parameters(self, names: list[str]) -> list[foxglove.Parameter]:
        """The cached values of ``names`` (all when empty), as ``<node>.<name>``."""
        with self._lock:
            rows = [(f"{node}.{n}", v) for node, table in self._params.items() for n, (v, _t) in table.items()]
        wanted = set(names)
        return [_foxglove_parameter(k, v) for k, v in sorted(rows) if not wanted or k in wanted]

    def set_parameters(self, parameters: list[foxglove.Parameter]) -> list[foxglove.Parameter]:
        """Set each through its node's SetParameters (waiting at most ``parameter_timeout``); returns what
        the parameters are afterwards.  A refusal or an unknown name keeps the old value and is reported."""
        out = []
        for fp in parameters:
            node, _, name = fp.name.partition(".")
            with self._lock:
                current = self._params.get(node, {}).get(name)
            if current is None or node not in self._param_services:
                self._status(f"{fp.name}: no such parameter (known: <node>.<name> of {', '.join(self._nodes)})")
                continue
            value, ros_type = current
            reason = NOT_FROM_HERE.get((node, name)) or self._set(node, name, to_ros_value(fp.get_value(), ros_type),
                                                                  ros_type)
            self.sets += 1
            if reason is None:
                with self._lock:
                    value = self._params.get(node, {}).get(name, (value, ros_type))[0]
            else:
                self.refused += 1
                self._status(f"{fp.name} refused: {reason}")
            out.append(_foxglove_parameter(fp.name, value))
        return out

    def _set(self, node: str, name: str, value, ros_type: Parameter.Type) -> str | None:
        """None when the node accepted ``value`` (the cache then holds it), else the reason."""
        try:
            msg = Parameter(name, ros_type, value).to_parameter_msg()
        except (TypeError, ValueError) as e:
            return f"{value!r} is not a {ros_type.name.lower()}: {e}"
        setter = self._param_services[node][2]
        done = threading.Event()
        fut = setter.call_async(SetParameters.Request(parameters=[msg]))
        fut.add_done_callback(lambda _f: done.set())
        if not done.wait(self._timeout):
            fut.cancel()
            return f"{node} did not answer within {self._timeout:g} s"
        result = fut.result().results[0]
        if not result.successful:
            return result.reason or "refused"
        with self._lock:
            self._params.setdefault(node, {})[name] = (parameter_value_to_python(msg.value), ros_type)
        return None

    def _status(self, text: str) -> None:
        self.get_logger().warning(text)
        self.server.publish_status(text, StatusLevel.Error)

    # -- housekeeping ------------------------------------------------------------------------------
    def _diagnostics(self) -> None:
        self.health.publish({"address": f"ws://{self.host}:{self.port}", "channels": len(self._channels),
                             "subscribed": len(self._subs), "forwarded": self.forwarded,
                             "parameter_sets": self.sets, "parameter_refusals": self.refused,
                             "slow_client_events": self._sdk_log.slow_client_events,
                             "transforms_sent": self.three_d.sent, "scenes_sent": self.three_d.scenes,
                             "rejected": self.three_d.rejected,
                             "left_out": ",".join(sorted(self.left_out)) or "-"})

    def on_exit(self) -> None:
        self._diagnostics()
        self.server.stop()

    def destroy_node(self) -> None:
        logging.getLogger("foxglove").removeHandler(self._sdk_log)
        self._reader.destroy()
        super().destroy_node()


def _qos_for(topic: str):
    """Best effort for the loop's topics (no acknowledgements asked of their writers); /diagnostics and the
    other transient-local ones as the recorder reads them."""
    return RECORD_QOS if topic in (TOPICS["diagnostics"], TOPICS["parameter_events"]) else LIVE_QOS


main = main_for(LiveNode)

if __name__ == "__main__":
    main()
