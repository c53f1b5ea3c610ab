"""Topic names, QoS, joint names and array layouts of the graph: their one home.

How a command identifies the measurement it answers
----------------------------------------------------
Every ``std_msgs/Float64MultiArray`` on the loop ends with the stamp of the
``/heli/joint_states`` message it answers, as two elements
``[..., stamp_sec, stamp_nanosec]`` (exact in float64).  The plant compares
that stamp with its latest measurement's to tell a fresh command from a stale
or missing one, and lockstep advances when the answer to the current step has
arrived.  ``layout.dim[0]`` labels the elements: its ``label`` is the
comma-separated element names, ``size`` and ``stride`` the element count.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from . import JOINT_NAMES

__all__ = [
    "TOPICS", "TOPIC_TYPES", "LOOP_TOPICS", "CONTROL_QOS", "MONITOR_QOS", "DIAGNOSTICS_QOS", "JOINT_NAMES",
    "InvalidMessage", "ArrayLayout", "COMMAND", "QUANTIZED", "PROGRESS", "APPLIED", "LOOP_WRITER_QOS", "RECORD_QOS",
    "LIVE_QOS", "message_class", "stamp_ns",
    "REALTIME_LOOP_QOS", "LOOP_READERS",
    "stamp_from_ns", "make_joint_state", "fill_joint_state", "leading_stamp", "take_all",
    "read_joint_state", "NODE_NAMES", "LOOP_PUBLISHERS", "expected_text", "parse_expected", "GUARDED_TOPICS",
    "RIG_STATE_TOPIC", "RIG_STATE_HZ",
]

#: Default topic names (remappable with --ros-args -r).
TOPICS = {
    "joint_states": "/heli/joint_states",
    "reference": "/heli/reference",
    "voltage_command": "/heli/voltage_command",
    "voltage_quantized": "/heli/voltage_quantized",
    "controller_state": "/heli/controller/state",
    "diagnostics": "/diagnostics",
    "clock": "/clock",
    "parameter_events": "/parameter_events",
    "recorder_progress": "/heli/recorder/progress",
    "parameters_applied": "/heli/controller/parameters_applied",
    "controller_learned": "/heli/controller/learned",
    "driver_transitions": "/heli_driver/transition_event",  # the driver's lifecycle (rclpy.lifecycle names it)
}

#: The driver's attitude whatever its state -- disarmed (the body moved by hand), armed or tripped -- at
#: ``RIG_STATE_HZ``, stamped with the driver's clock: for a person checking the encoders (docs/aero2.md), never
#: for the controller (its loop topic is /heli/joint_states).  Not in TOPICS: not recorded, no loop publisher,
#: no count.
RIG_STATE_TOPIC = "/heli/rig/joint_states"
RIG_STATE_HZ = 50.0

#: The message type of each topic (what the recorder writes into the bag's schemas).
TOPIC_TYPES = {
    "joint_states": "sensor_msgs/msg/JointState",
    "reference": "sensor_msgs/msg/JointState",
    "voltage_command": "std_msgs/msg/Float64MultiArray",
    "voltage_quantized": "std_msgs/msg/Float64MultiArray",
    "controller_state": "std_msgs/msg/Float64MultiArray",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "clock": "rosgraph_msgs/msg/Clock",
    "parameter_events": "rcl_interfaces/msg/ParameterEvent",
    "recorder_progress": "std_msgs/msg/Float64MultiArray",
    "parameters_applied": "std_msgs/msg/Float64MultiArray",
    "controller_learned": "std_msgs/msg/Float64MultiArray",
    "driver_transitions": "lifecycle_msgs/msg/TransitionEvent",
}
#: The loop's topics: published once per step (the recorder waits for their publishers before
#: it subscribes to the measurements, so no step goes unrecorded).
LOOP_TOPICS = ("reference", "voltage_command", "voltage_quantized", "controller_state")

#: Node names of the graph.
NODE_NAMES = {"sim": "heli_sim", "controller": "heli_controller", "quantizer": "heli_quantizer",
              "driver": "heli_driver", "recorder": "heli_recorder", "live": "heli_foxglove"}
#: The recorder's second node, whose subscriptions read the loop (its measurement subscription, last,
#: tells the orchestrator and the plant that the bag will hold the first measurement).
READER_NODE = f"{NODE_NAMES['recorder']}_reader"

#: Who publishes each topic the loop nodes subscribe to (keys of TOPICS -> keys of NODE_NAMES), in
#: the sim graph; the hardware graph's plant is the driver (heli_bringup.graphs says it per graph and
#: passes it to every node as ``expected_publishers``).  Any other publisher there is foreign.
LOOP_PUBLISHERS = {"joint_states": "sim", "voltage_command": "controller", "voltage_quantized": "quantizer"}
#: The topics each loop node watches for foreign publishers (keys of NODE_NAMES -> keys of TOPICS).
GUARDED_TOPICS = {"sim": ("voltage_quantized",), "controller": ("joint_states",),
                  "quantizer": ("voltage_command",), "driver": ("joint_states", "voltage_command", "voltage_quantized")}


def expected_text(publishers: dict[str, str]) -> str:
    """``{topic key: node key}`` as the ``expected_publishers`` parameter: ``topic=node,...``."""
    return ",".join(f"{TOPICS[t]}={NODE_NAMES[n]}" for t, n in sorted(publishers.items()))


def parse_expected(text: str) -> dict[str, str]:
    """The ``expected_publishers`` parameter as ``{topic name: node name}`` (ValueError if malformed)."""
    out = {}
    for item in (i.strip() for i in text.split(",")):
        if not item:
            continue
        topic, sep, node = item.partition("=")
        if not sep or not topic.startswith("/") or not node or "/" in node:
            raise ValueError(f"expected_publishers wants /topic=node items separated by commas, got {item!r}")
        out[topic] = node
    return out


#: The control loop: every message matters (lockstep waits for each), so reliable; a short
#: history because a late measurement is worth nothing to a controller.
CONTROL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: The loop's readers in real time on a rig (``loop_reader: best_effort``, config/hardware.yaml): a reliable
#: reader that lost samples while its process stalled delivers nothing newer until the writer repairs the
#: gap (measured: 1.3 s of silence after a 1 s SIGSTOP of the controller); in real time a late sample is
#: worth nothing (no driver applies an answer older than its command_timeout), so best effort takes what
#: arrives.  Matched with the keep-all reliable writers as it is (lockstep keeps CONTROL_QOS).
REALTIME_LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                               durability=DurabilityPolicy.VOLATILE)
#: A loop node's ``loop_reader`` parameter: its readers' QoS.
LOOP_READERS = {"reliable": CONTROL_QOS, "best_effort": REALTIME_LOOP_QOS}
#: The loop's writers: keep-all, so that a reader which falls behind (the recorder, reading keep-all)
#: gets every sample late instead of losing the oldest (rclpy-graph-facts: only keep-all on both sides
#: lost nothing).  Readers with a keep-last history (the loop nodes, ros2 topic echo) do not hold
#: the writer back.
LOOP_WRITER_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
#: The recorder's readers: keep-all (see LOOP_WRITER_QOS); in lockstep the plant also waits for the
#: recorder's progress (heli_sim), so the queue stays short.
RECORD_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: The live view (heli_foxglove): best effort, so a loop writer spends no acknowledgement traffic on it (a
#: plot can miss a sample; a bag cannot: the recorder reads RECORD_QOS).
LIVE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)
#: Observers (tests, status line): reliable with a deep queue.
MONITOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: /diagnostics: transient local, so a recorder or monitor that comes late still gets the last 60 reports -- a
#: minute at one a second, past the orchestrator's 30 s wait for its nodes (at 20, a fresh-clone run whose graph
#: took 27 s to come up recorded 3 of a node's 29 reports too few) -- and volatile subscribers such as rqt or
#: Foxglove match it as well.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=60, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)


class InvalidMessage(ValueError):
    """A message that must be rejected; ``reason`` is a short key for the diagnostics counters."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (e.g. a topic type from the graph or a bag schema)."""
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def stamp_from_ns(ns: int, out=None):
    """Fill (or make) a builtin_interfaces/Time from integer nanoseconds."""
    if out is None:
        from builtin_interfaces.msg import Time

        out = Time()
    out.sec, out.nanosec = divmod(int(ns), 1_000_000_000)
    return out


@dataclass(frozen=True)
class ArrayLayout:
    """A labelled Float64MultiArray layout: ``names`` then the answered stamp (sec, nanosec)."""

    names: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.names) + 2

    @property
    def label(self) -> str:
        return ",".join(self.names + ("stamp_sec", "stamp_nanosec"))

    def make(self) -> Float64MultiArray:
        """A preallocated message with this layout (fill with :meth:`fill`)."""
        msg = Float64MultiArray()
        msg.layout.dim = [MultiArrayDimension(label=self.label, size=self.size, stride=self.size)]
        msg.layout.data_offset = 0
        msg.data = [0.0] * self.size
        return msg

    def fill(self, msg: Float64MultiArray, values, answered_ns: int) -> Float64MultiArray:
        sec, nsec = divmod(int(answered_ns), 1_000_000_000)
        data = values.tolist() if isinstance(values, np.ndarray) else [float(v) for v in values]
        data += (float(sec), float(nsec))
        msg.data = data
        return msg

    def read(self, msg: Float64MultiArray, bound: float = math.inf) -> tuple[tuple[float, ...], int]:
        """``(values, answered_stamp_ns)``; raises :class:`InvalidMessage` if malformed, or
        ``out_of_range`` if a value's magnitude exceeds ``bound``.

        Plain floats, not numpy: a numpy call on a few elements costs more than the work (docs/performance.md)."""
        data = msg.data
        if len(data) != self.size:
            raise InvalidMessage("wrong_length", f"expected {self.size} elements ({self.label}), got {len(data)}")
        values = tuple(data[: self.size - 2].tolist())  # the message holds an array('d')
        if not all(map(math.isfinite, values)):
            raise InvalidMessage("non_finite", f"non-finite value in {list(values)}")
        if bound < math.inf and max(map(abs, values)) > bound:
            raise InvalidMessage("out_of_range", f"{list(values)} beyond +/-{bound:g}")
        sec, nsec = data[-2], data[-1]
        if not (math.isfinite(sec) and math.isfinite(nsec) and sec >= 0 and 0 <= nsec < 1e9
                and sec == int(sec) and nsec == int(nsec)):
            raise InvalidMessage("bad_stamp", f"answered stamp ({sec}, {nsec}) is not a valid time")
        return values, int(sec) * 1_000_000_000 + int(nsec)


#: /heli/voltage_command: u = [V_p, V_y] before quantization.
COMMAND = ArrayLayout(("V_p", "V_y"))
#: /heli/voltage_quantized: H(u), what the plant applies.
QUANTIZED = ArrayLayout(("H_p", "H_y"))
#: /heli/recorder/progress: messages the recorder has written, then the stamp of the last measurement
#: written (a lockstep plant stays within its ``recorder_window`` of it).
PROGRESS = ArrayLayout(("written",))
#: /heli/controller/parameters_applied: the parameter changes the controller has accepted since its
#: start, then the stamp of the measurement from which they are in effect (published when one lands;
#: with /parameter_events it is the run's parameter timeline: heli rerun).
APPLIED = ArrayLayout(("accepted",))


def make_joint_state() -> JointState:
    msg = JointState()
    msg.name = list(JOINT_NAMES)
    msg.position = [0.0, 0.0]
    msg.velocity = [0.0, 0.0]
    return msg


def fill_joint_state(msg: JointState, ns: int, position, velocity) -> JointState:
    stamp_from_ns(ns, msg.header.stamp)
    msg.position = [float(position[0]), float(position[1])]
    msg.velocity = [float(velocity[0]), float(velocity[1])]
    return msg


_JOINTS = list(JOINT_NAMES)
_JOINTS_SWAPPED = _JOINTS[::-1]


def read_joint_state(msg: JointState) -> tuple[int, tuple[float, float], tuple[float, float]]:
    """``(stamp_ns, position (pitch, yaw), velocity (pitch, yaw))``; joints may come in any order.

    Raises :class:`InvalidMessage` for unknown or missing joints, wrong lengths and NaN/Inf.
    """
    names = msg.name
    if names != _JOINTS and names != _JOINTS_SWAPPED:
        raise InvalidMessage("unknown_joints", f"expected joints {_JOINTS}, got {list(names)}")
    position, velocity = msg.position, msg.velocity
    if len(position) != 2 or len(velocity) != 2:
        raise InvalidMessage("wrong_length", f"position/velocity need 2 entries, got "
                                             f"{len(position)}/{len(velocity)}")
    p0, p1 = position
    v0, v1 = velocity
    if not (math.isfinite(p0) and math.isfinite(p1) and math.isfinite(v0) and math.isfinite(v1)):
        raise InvalidMessage("non_finite", f"non-finite joint state {list(position)} {list(velocity)}")
    if names[0] != _JOINTS[0]:
        p0, p1, v0, v1 = p1, p0, v1, v0
    return stamp_ns(msg.header.stamp), (float(p0), float(p1)), (float(v0), float(v1))


def leading_stamp(data: bytes) -> int | None:
    """The stamp a serialized message starts with — sensor_msgs/JointState's header.stamp,
    rosgraph_msgs/Clock's clock (CDR: 4-byte encapsulation, then int32 sec, uint32 nanosec) — in ns,
    without decoding the message."""
    if len(data) < 12:
        return None
    sec, nsec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    return sec * 1_000_000_000 + nsec


def take_all(sub) -> list:
    """Everything a raw subscription holds, as (CDR bytes, message info) pairs: for the observers (recorder,
    live view), whose subscriptions no executor spins (one wake-up per period, not a callback per message)."""
    got = []
    with sub.handle:
        while (m := sub.handle.take_message(sub.msg_type, True)) is not None:
            got.append(m)
    return got
