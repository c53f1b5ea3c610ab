"""heli_recorder: records the graph's topics into a rosbag2-compatible MCAP bag (heli_bag.storage).

Messages are taken serialized and go to the bag undecoded.  The hot path avoids the executor: the
subscriptions belong to a second node, ``heli_recorder_reader``, that no executor spins, and a wall timer
(``take_period``, 50 ms) takes everything they hold, merges the topics by receive time and writes it — one
wake-up per 50 ms instead of an executor callback per message (docs/design-notes.md).  Times, as rosbag2
records them: ``log_time`` is the rmw receive timestamp (sim time when ``use_sim_time`` is set: the plant
time of the last /clock message received before it, when /clock is recorded, else the node's clock),
``publish_time`` the rmw source timestamp (both from the message info that ``take_message`` returns).

Start-up order, so that no step of the loop goes unrecorded: subscribe to the
loop topics; once they and the plant have publishers, snapshot the parameters of
the nodes publishing them (an MCAP metadata record per node); then subscribe to
the other topics, with the QoS their publishers offer (a transient-local
/diagnostics publisher hands over what it published before), and last to
/heli/joint_states, which the plant waits for before its first step.
The bag is flushed every ``flush_period`` s of wall time and closed on the way out.

Nothing lost, nothing silent: every topic is read keep-all (the loop's writers are keep-all
too: heli_msgs_py.interface), the recorder publishes its progress (/heli/recorder/progress,
every 50 measurements) for a lockstep plant to wait on, and on the way out it keeps
receiving until it holds what every node reports it published (their final /diagnostics;
heli_nodekit.counts), for at most ``drain_timeout`` s.  It stores those counts in the bag
(MCAP metadata ``heli_recording``: per topic "published recorded") and logs any loss.
"""

from __future__ import annotations

import errno
import functools
import os
import time

import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from heli_msgs_py.interface import (CONTROL_QOS, LOOP_TOPICS, NODE_NAMES, PROGRESS, READER_NODE, RECORD_QOS,
                                    TOPIC_TYPES, TOPICS, leading_stamp)
from heli_nodekit.counts import PublishedCounts, missing
from heli_nodekit.exit_codes import Exit
from heli_nodekit.health import Health
from heli_nodekit.observer import RawReader, fetch_parameters, parameter_clients
from heli_nodekit.params import ParamSpec, declare
from heli_nodekit.runner import StartupError, main_for

from .storage import COUNTS_RECORD, INFINITE_DURATION, PARAMETERS_RECORD, BagWriter

__all__ = ["RecorderNode", "recorder_specs", "qos_dict", "main"]

#: s between the recorder's readers seeing every loop publisher and its measurement subscription (which
#: starts the plant): the time the other processes' writers get to match the readers (_gate_open).
GATE_SETTLE = 1.5

_GRAPH_NODES = ",".join(NODE_NAMES[k] for k in ("sim", "driver", "controller", "quantizer"))


def recorder_specs() -> list[ParamSpec]:
    return [
        ParamSpec("output", "", "bag directory to create (must not exist or be empty)", read_only=True),
        ParamSpec("topics", "", "comma-separated topics to record (empty: every graph topic)", read_only=True),
        ParamSpec("compression", "zstd", "chunk compression", choices=("zstd", "lz4", "none"), read_only=True),
        ParamSpec("chunk_size", 786432, "chunk size, bytes (rosbag2's default)", lo=4096, hi=1 << 30,
                  read_only=True),
        ParamSpec("take_period", 0.05, "take what the subscriptions hold every this many wall seconds", lo=0.001,
                  hi=0.5, read_only=True),
        ParamSpec("flush_period", 1.0, "write the open chunk to disk every this many wall seconds", lo=0.05,
                  hi=60.0, read_only=True),
        ParamSpec("snapshot_nodes", _GRAPH_NODES, "comma-separated nodes whose parameters are stored at start",
                  read_only=True),
        ParamSpec("nice", 10, "raise this process's nice value: recording can lag (its queues hold 2 s), the "
                  "control loop cannot", lo=0, hi=19, read_only=True),
        ParamSpec("snapshot_timeout", 5.0, "wait this long for the parameter snapshot, s", lo=0.0, hi=60.0,
                  read_only=True),
        ParamSpec("drain_timeout", 10.0, "on the way out, keep receiving until every node's published count is "
                  "recorded, for at most this long, s", lo=0.0, hi=600.0, read_only=True),
    ]


def _duration(d) -> dict:
    ns = d.nanoseconds
    if ns >= 9223372036854775807:
        return dict(INFINITE_DURATION)
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def qos_dict(q: QoSProfile) -> dict:
    """A publisher's offered QoS in rosbag2's version-9 form (rmw policy strings)."""
    return {"history": q.history.name.lower(), "depth": int(q.depth), "reliability": q.reliability.name.lower(),
            "durability": q.durability.name.lower(), "deadline": _duration(q.deadline),
            "lifespan": _duration(q.lifespan), "liveliness": q.liveliness.name.lower(),
            "liveliness_lease_duration": _duration(q.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}


def _yaml_value(v) -> str:
    return yaml.safe_dump(list(v) if isinstance(v, (list, tuple)) or hasattr(v, "tolist") else v,
                          default_flow_style=True).split("\n...")[0].strip()


#: Publish the progress every this many measurements.
PROGRESS_EVERY = 50
#: The node that holds the recorder's subscriptions (never spun: it only takes what arrived).
#: Nodes still running when the recorder stops send no final report: wait this long for more, s.
DRAIN_LEAST = 1.0


class RecorderNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAMES["recorder"], **kwargs)
        p = declare(self, recorder_specs())
        if not p["output"]:
            raise StartupError("heli_recorder: parameter 'output' (the bag directory) is required")
        if p["nice"]:
            os.nice(p["nice"])
        self.health = Health(self)
        own = TOPICS["recorder_progress"]
        names = [t.strip() for t in p["topics"].split(",") if t.strip()] or [t for t in TOPICS.values() if t != own]
        self.drain_seconds = p["drain_timeout"]  # heli_nodekit.runner: drained() is asked until then
        self._stopped_at = None
        self.counts = PublishedCounts()
        self._progress = PROGRESS.make()
        self._pub_progress = self.create_publisher(Float64MultiArray, own, CONTROL_QOS)
        self._measurements = 0
        by_name = {v: k for k, v in TOPICS.items()}
        self.bag = BagWriter(p["output"], compression=p["compression"], chunk_size=p["chunk_size"])
        self._pending = {n: TOPIC_TYPES.get(by_name.get(n, "")) for n in names}  # None: ask the graph
        self._loop = {TOPICS[k] for k in LOOP_TOPICS} & set(names)
        if self.get_parameter("use_sim_time").value and TOPICS["clock"] in names:
            self._loop.add(TOPICS["clock"])
        self._last = TOPICS["joint_states"] if TOPICS["joint_states"] in names else None
        self._diagnostics_topic = TOPICS["diagnostics"]
        # log time: the receive time, or with use_sim_time the plant time of the last /clock received
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self._clock_topic = TOPICS["clock"] if TOPICS["clock"] in names else None
        self._sim_ns = None
        # the subscriptions' node: never spun, so no executor callback runs per message (_take reads them)
        self._reader = RawReader(self, READER_NODE)
        self._subs = self._reader.subs
        self._types: dict[str, str] = {}
        self._handles = {}
        self._snapshot_nodes = [n.strip() for n in p["snapshot_nodes"].split(",") if n.strip()]
        self._snapshot_timeout = p["snapshot_timeout"]
        self._snapshot_started = None
        self._snapshot_waiting: set[str] = set()
        self._gate_open_at = None
        self._param_clients = []
        self.received = 0
        self.finished = False
        self.exit_code = 0
        self.io_error = ""
        self.lost_after_error = 0
        self._plant_ns = None  # stamp of the last measurement received
        self._safe_plant_ns = None  # ... at the last successful flush: the bag holds the run up to here
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._setup_timer = self.create_timer(0.02, self._setup, clock=wall)
        self.create_timer(p["take_period"], self._take, clock=wall)
        self.create_timer(p["flush_period"], self._flush, clock=wall)
        self.create_timer(1.0, self._diagnostics, clock=wall)
        self.get_logger().info(f"recording {len(names)} topics to {self.bag.bag_dir}")

    # -- start-up ---------------------------------------------------------------------------
    def _subscribe(self, topic: str, type_name: str) -> None:
        infos = self.get_publishers_info_by_topic(topic)
        qos = QoSProfile(**{k: getattr(RECORD_QOS, k) for k in ("history", "depth", "reliability", "durability")})
        if infos and all(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos):
            qos.reliability = ReliabilityPolicy.BEST_EFFORT  # a reliable reader would not match
        if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL  # get what they published before we came
        self._types[topic] = type_name
        self._reader.subscribe(topic, type_name, qos)

    def _channel(self, topic: str):
        """The bag channel, made on the first message: by then the publishers (and their QoS) are known."""
        infos = self.get_publishers_info_by_topic(topic)
        handle = self._handles[topic] = self.bag.add_topic(topic, self._types[topic],
                                                           [qos_dict(i.qos_profile) for i in infos])
        return handle

    def _setup(self) -> None:
        if not self._gate_open():
            return
        graph = None
        for topic, typ in list(self._pending.items()):
            if topic == self._last:
                continue
            if typ is None:
                graph = graph or dict(self.get_topic_names_and_types())
                if topic not in graph:
                    continue  # not yet advertised: ask again on the next tick
                typ = graph[topic][0]
            self._subscribe(topic, typ)
            del self._pending[topic]
        if self._last in self._pending:  # last: the plant starts when this subscription appears
            self._subscribe(self._last, self._pending.pop(self._last))
        if not self._pending:
            self._setup_timer.cancel()
            self.get_logger().info("all topics subscribed")

    def _gate_open(self) -> bool:
        """Subscribed to the loop topics, their publishers and the plant are there, parameters stored."""
        if self._gate_open_at is not None:
            # the publishers match this reader a moment later: a writer sends only to readers it has matched,
            # and only its own process can tell when it has (the plant checks its writers, heli_sim.sim_node
            # _ready); the others get GATE_SETTLE s (docs/design-notes.md "First messages and matching")
            return time.monotonic() - self._gate_open_at >= GATE_SETTLE
        for topic in self._loop & set(self._pending):
            self._subscribe(topic, self._pending.pop(topic))
        plant = [TOPICS["joint_states"]] if self._last else []
        if any(self._subs[t].get_publisher_count() < 1 for t in self._loop) or \
                any(self.count_publishers(t) < 1 for t in plant):
            return False
        if self._snapshot_started is None and not self._start_snapshot(sorted(self._loop) + plant):
            return False
        self._snapshot_poll()
        if self._snapshot_waiting and time.monotonic() - self._snapshot_started < self._snapshot_timeout:
            return False
        if self._snapshot_waiting:
            self.get_logger().warning(f"no parameter snapshot from {sorted(self._snapshot_waiting)}")
            self._snapshot_waiting.clear()
        self._gate_open_at = time.monotonic()
        return False

    def _start_snapshot(self, topics: list[str]) -> bool:
        """Ask every node publishing the loop's topics (that ``snapshot_nodes`` names) for its parameters;
        ``False`` while a publisher's node is not discovered yet."""
        nodes = {i.node_name for t in topics for i in self.get_publishers_info_by_topic(t)}
        if any(n.startswith("_NODE_NAME_UNKNOWN") for n in nodes):
            return False
        self._snapshot_started = time.monotonic()
        for node in sorted(nodes & set(self._snapshot_nodes)):
            self._snapshot_waiting.add(node)
            self._param_clients.append((node, *parameter_clients(self, node)))
        return True

    def _snapshot_poll(self) -> None:
        """Send each request once its service is matched (a request sent earlier can be lost)."""
        for entry in list(self._param_clients):
            node, lister, getter = entry
            if lister.service_is_ready() and getter.service_is_ready():
                self._param_clients.remove(entry)
                fetch_parameters(lister, getter, functools.partial(self._on_values, node))

    def _on_values(self, node, names, values) -> None:
        values = {n: _yaml_value(parameter_value_to_python(v)) for n, v in zip(names, values)}
        self.bag.add_metadata(f"{PARAMETERS_RECORD}/{node}", values)
        self.bag.custom_data[f"{PARAMETERS_RECORD}/{node}"] = yaml.safe_dump(
            {n: yaml.safe_load(v) for n, v in values.items()}, default_flow_style=True).strip()
        self._snapshot_waiting.discard(node)

    # -- hot path ---------------------------------------------------------------------------
    def _take(self) -> None:
        """Everything the subscriptions hold, in receive order across the topics, into the bag."""
        for received_ns, source_ns, topic, data in self._reader.take():
            self._on_message(topic, data, received_ns, source_ns)

    def _log_time(self, topic: str, data: bytes, received_ns: int) -> int:
        if not self._sim_time:
            return received_ns
        if topic == self._clock_topic:
            self._sim_ns = leading_stamp(data)
        if self._clock_topic is not None and self._sim_ns is not None:
            return self._sim_ns
        return self.get_clock().now().nanoseconds

    def _on_message(self, topic: str, data: bytes, received_ns: int, source_ns: int) -> None:
        if self.io_error:
            self.lost_after_error += 1
            return
        try:
            handle = self._handles.get(topic) or self._channel(topic)
            self.bag.write(handle, self._log_time(topic, data, received_ns), source_ns or received_ns, data)
        except OSError as e:
            self._failed(e)
            return
        self.received += 1
        if topic == self._last:
            self._plant_ns = leading_stamp(data)
            self._measurements += 1
            if self._measurements % PROGRESS_EVERY == 0 and self._plant_ns is not None:
                self._pub_progress.publish(PROGRESS.fill(self._progress, [self.received], self._plant_ns))
        elif topic == self._diagnostics_topic:
            self._count(data)

    def _count(self, data: bytes) -> None:
        try:
            self.counts.add_array(deserialize_message(data, DiagnosticArray))
        except Exception as e:  # noqa: BLE001 -- rclpy raises its own error types for bytes it cannot decode
            self.get_logger().warning(f"a /diagnostics message could not be read: {e}", throttle_duration_sec=5.0)

    # -- the way out -------------------------------------------------------------------------
    def recorded(self) -> dict[str, int]:
        """Messages recorded per subscribed topic (silent ones with 0)."""
        return {t: (self.bag.topics[t].count if t in self.bag.topics else 0) for t in self._subs}

    def drained(self) -> bool:
        """Asked by the runner after the stop: everything the nodes report published is recorded, and they
        have sent their final reports (or :data:`DRAIN_LEAST` s passed: nodes that still run)."""
        now = time.monotonic()
        if self._stopped_at is None:
            self._stopped_at = now
        if self.io_error:
            return True
        if missing(self.counts.compare(self.recorded())):
            return False
        return self.counts.all_final() or now - self._stopped_at >= DRAIN_LEAST

    def _flush(self) -> None:
        if self.io_error:
            return
        plant_ns = self._plant_ns
        try:
            self.bag.flush()
        except OSError as e:
            self._failed(e)
            return
        self._safe_plant_ns = plant_ns

    def safe_until(self) -> str:
        """Up to which plant time the bag holds the run (the last flushed measurement)."""
        if self._safe_plant_ns is None:
            return "no measurement was flushed yet"
        return f"plant time {self._safe_plant_ns * 1e-9:.3f} s"

    def _failed(self, e: OSError) -> None:
        """An I/O error: stop recording, say up to when the bag is safe, end the process (Exit.BAG_IO)."""
        self.io_error = f"{e.strerror or e} (errno {e.errno}: {errno.errorcode.get(e.errno, '?')})"
        self.bag.abandon()
        self.get_logger().error(f"cannot write {self.bag.path}: {self.io_error}; the bag is safe up to "
                                f"{self.safe_until()}; `heli bag recover {self.bag.bag_dir}` makes it whole")
        self._diagnostics()
        self.finished = True
        self.exit_code = Exit.BAG_IO

    def _diagnostics(self) -> None:
        values = {"received": self.received, "topics": len(self._subs),
                  "waiting_for": ",".join(sorted(self._pending)) or "-",
                  **{f"recorded[{t.name}]": t.count for t in self.bag.topics.values()}}
        if self.io_error:
            values.update(io_error=self.io_error, safe_until=self.safe_until(), lost_after_error=self.lost_after_error)
            self.health.publish(values, level=DiagnosticStatus.ERROR, message=f"cannot write the bag: {self.io_error}")
        else:
            self.health.publish(values)

    def on_exit(self) -> None:
        self._take()  # what arrived since the last tick
        if self.io_error:
            return  # abandoned: no summary to write (heli bag recover)
        for topic in self._subs:  # a subscribed topic that stayed silent is listed with 0 messages
            if topic not in self._handles:
                self._channel(topic)
        rows = self.counts.compare(self.recorded())
        lost = missing(rows)
        try:
            self.bag.add_metadata(COUNTS_RECORD, {t: f"{p} {r}" for t, (p, r) in rows.items()})
            self.bag.close()
        except OSError as e:
            self._failed(e)
            return
        if lost:
            self.get_logger().error(f"missed {sum(lost.values())} published messages: "
                                    + ", ".join(f"{t} {n}" for t, n in lost.items()))
        self.get_logger().info(f"closed {self.bag.bag_dir} ({self.received} messages)")

    def destroy_node(self) -> None:
        self._reader.destroy()
        super().destroy_node()


main = main_for(RecorderNode)

if __name__ == "__main__":
    main()
