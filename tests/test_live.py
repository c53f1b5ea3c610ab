"""The live view (heli_foxglove, heli_foxglove/live_node.py) through a real WebSocket client speaking
Foxglove's protocol (subprotocol foxglove.sdk.v1: JSON text frames with an ``op``, binary message frames
``0x01 | subscription id u32 | log time u64 | payload``), against real nodes in their own processes."""

from __future__ import annotations

import json
import re
import signal
import struct
import sys
import time

import pytest
from mcap_ros2.decoder import DecoderFactory
from websockets.sync.client import connect

from conftest import BASE_DOMAIN
from heli_msgs_py.schema import message_definition
from rosutil import Graph, NodeProc, RosProbe

DOMAIN = BASE_DOMAIN + 2


def _port(proc, timeout=60.0) -> int:
    """The port the live node says it serves on (it is started with port 0: any free one)."""
    proc.wait_for("serving ws://", timeout=timeout)
    return int(re.search(r"serving ws://[\d.]+:(\d+)", proc.output()).group(1))


def _settled(port: int, topics=("/heli/joint_states", "/heli/reference", "/heli/voltage_command",
                                 "/heli/voltage_quantized", "/heli/controller/state")) -> None:
    """Wait until the live node has a channel for each of ``topics``: a client that connects while a channel
    is being created can find it unknown to its session (foxglove-sdk 0.30.3; see the replay test)."""
    c = Client(port)
    try:
        c.pump(lambda: all(t in c.channels for t in topics), timeout=60)
    finally:
        c.close()
    time.sleep(0.5)


class Client:
    """A Foxglove WebSocket client: what it received, by kind."""

    def __init__(self, port: int, rcvbuf: int | None = None):
        """``rcvbuf``: the socket's receive buffer, set before it connects (so the window it offers stays small)."""
        sock = None
        if rcvbuf is not None:
            import socket

            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
            sock.settimeout(20)
            sock.connect(("127.0.0.1", port))
        # no keepalive pings: a client that stops reading (max_queue frames queued) never sees the pong, and the
        # library would close the connection after ping_interval + ping_timeout (40 s) -- before a loaded
        # machine's server fills its outbox (a CI run: "Connection closed by client", no "outbox ... full")
        self._connection = connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], open_timeout=20,
                                   max_size=None, sock=sock, ping_interval=None, close_timeout=2)
        self.ws = self._connection.__enter__()
        self.info = json.loads(self.ws.recv(timeout=20))
        self.channels: dict[str, dict] = {}
        self.ops: list[dict] = []
        self.data: list[tuple[int, int, bytes]] = []  # (subscription id, log time, payload)

    def send(self, op: str, **fields) -> None:
        self.ws.send(json.dumps({"op": op, **fields}))

    def pump(self, until, timeout: float = 20.0) -> None:
        """Receive until ``until()`` holds (AssertionError after ``timeout`` s)."""
        end = time.monotonic() + timeout
        while not until():
            left = end - time.monotonic()
            assert left > 0, f"timed out; ops seen: {[o['op'] for o in self.ops][-20:]}"
            try:
                m = self.ws.recv(timeout=min(left, 1.0))
            except TimeoutError:
                continue
            if isinstance(m, bytes):
                if m[0] == 0x01:
                    sub, ts = struct.unpack_from("<IQ", m, 1)
                    self.data.append((sub, ts, m[13:]))
                continue
            d = json.loads(m)
            self.ops.append(d)
            if d["op"] == "advertise":
                self.channels.update({c["topic"]: c for c in d["channels"]})

    def reply(self, op: str, request_id: str | None = None) -> dict | None:
        return next((o for o in self.ops if o["op"] == op and (request_id is None or o.get("id") == request_id)),
                    None)

    def close(self) -> None:
        self._connection.__exit__(None, None, None)


@pytest.fixture(scope="module")
def live_graph():
    """A lockstep sim graph with the live view, long enough for every test of this module."""
    from sensor_msgs.msg import JointState

    from heli_msgs_py.interface import RECORD_QOS, TOPICS, read_joint_state

    probe = RosProbe("live_probe", domain=DOMAIN)
    seen = {}

    def on_js(msg):
        ns, pos, vel = read_joint_state(msg)
        seen[ns] = (tuple(pos), tuple(vel))

    probe.node.create_subscription(JointState, TOPICS["joint_states"], on_js, RECORD_QOS)
    g = Graph("--realtime", "--duration", "300", "--live", "0", domain=DOMAIN)
    try:
        port = _port(g)
        g.wait_for("graph up", timeout=60)
        # the probe is no node of the graph: on a loaded machine its reader can match the sim's writer after
        # the loop started (a fresh-clone run: its first measurement at 1.72 s, the client's at 1.04 s); from
        # its first measurement on it gets every one (reliable), so a client connecting later is comparable
        end = time.monotonic() + 60
        while not seen:
            assert time.monotonic() < end and g.proc.poll() is None, "the probe got no measurement\n" + g.output()
            time.sleep(0.05)
        _settled(port)
        yield g, port, probe, seen
    finally:
        g.stop()
        probe.close()


def test_a_client_gets_the_graph_s_measurements_as_the_sim_published_them(live_graph):
    g, port, _probe, seen = live_graph
    c = Client(port)
    try:
        assert c.info["op"] == "serverInfo" and "parameters" in c.info["capabilities"]
        c.pump(lambda: "/heli/joint_states" in c.channels)
        js = c.channels["/heli/joint_states"]
        assert (js["encoding"], js["schemaName"], js["schemaEncoding"]) == ("cdr", "sensor_msgs/msg/JointState",
                                                                            "ros2msg")
        assert js["schema"] == message_definition("sensor_msgs/msg/JointState")  # the recorder's text
        c.send("subscribe", subscriptions=[{"id": 5, "channelId": js["id"]}])
        c.pump(lambda: len(c.data) >= 50)
    finally:
        c.close()
    from mcap.records import Schema

    decode = DecoderFactory().decoder_for("cdr", Schema(id=1, name=js["schemaName"], encoding="ros2msg",
                                                        data=js["schema"].encode()))
    decoded = []
    for sub, _ts, payload in c.data:
        assert sub == 5
        m = decode(payload)
        decoded.append((m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m))
    end = time.monotonic() + 20
    while not all(ns in seen for ns, _m in decoded):  # the probe (reliable) may still be behind the client
        assert time.monotonic() < end, [ns for ns, _m in decoded if ns not in seen]
        time.sleep(0.05)
    for ns, m in decoded:  # each the same measurement the probe got over ROS
        assert (tuple(m.position), tuple(m.velocity)) == seen[ns]


def _controller_k1(probe) -> list[float]:
    from rcl_interfaces.srv import GetParameters

    client = probe.node.create_client(GetParameters, "/heli_controller/get_parameters")
    res = probe.call(client, GetParameters.Request(names=["k1"]))
    return list(res.values[0].double_array_value)


def test_parameters_are_listed_and_set_through_the_protocol_and_a_refusal_gives_the_node_s_reason(live_graph):
    _g, port, probe, _seen = live_graph
    before = _controller_k1(probe)
    c = Client(port)
    try:
        wanted, names = {"heli_controller.k1", "heli_quantizer.delta", "heli_sim.case"}, set()
        end = time.monotonic() + 30
        while not wanted <= names:  # every node's parameters, once each has answered (asked every 2 s)
            assert time.monotonic() < end, names
            tag = f"all{time.monotonic()}"
            c.send("getParameters", parameterNames=[], id=tag)
            c.pump(lambda: c.reply("parameterValues", tag) is not None)
            names = {p["name"] for p in c.reply("parameterValues", tag)["parameters"]}
            time.sleep(0.2)
        c.send("setParameters", parameters=[{"name": "heli_controller.k1", "value": [12, before[1]]}], id="ok")
        c.pump(lambda: c.reply("parameterValues", "ok") is not None)
        assert c.reply("parameterValues", "ok")["parameters"][0]["value"] == [12.0, before[1]]
        assert _controller_k1(probe) == [12.0, before[1]]  # over ROS: the node has it
        c.send("setParameters", parameters=[{"name": "heli_controller.k1", "value": [-1.0, before[1]]}], id="no")
        c.pump(lambda: c.reply("parameterValues", "no") is not None and c.reply("status") is not None)
        assert c.reply("parameterValues", "no")["parameters"][0]["value"] == [12.0, before[1]]  # the old value
        status = c.reply("status")["message"]
        assert "heli_controller.k1 refused" in status and "k1 must be in" in status, status
        assert _controller_k1(probe) == [12.0, before[1]]
        c.send("setParameters", parameters=[{"name": "heli_controller.k1", "value": before}], id="back")
        c.pump(lambda: c.reply("parameterValues", "back") is not None)
    finally:
        c.close()
    assert _controller_k1(probe) == before


def test_bad_clients_do_not_stop_the_server_serving_the_others(live_graph):
    """Malformed JSON, unknown channel ids, subscribe/unsubscribe storms and 50 connect/disconnect cycles
    next to a client that keeps receiving."""
    g, port, _probe, _seen = live_graph
    watcher = Client(port)
    try:
        watcher.pump(lambda: "/heli/joint_states" in watcher.channels)
        watcher.send("subscribe", subscriptions=[{"id": 1, "channelId": watcher.channels["/heli/joint_states"]["id"]}])
        watcher.pump(lambda: len(watcher.data) >= 10)
        bad = Client(port)
        bad.ws.send("{not json")
        bad.ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 9, "channelId": 987654}]}))
        bad.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [424242]}))
        bad.ws.send(json.dumps({"op": "nonsense"}))
        bad.ws.send(b"\x07\x00\x01")
        bad.close()
        storm = Client(port)
        storm.pump(lambda: "/heli/joint_states" in storm.channels)
        cid = storm.channels["/heli/joint_states"]["id"]
        for i in range(200):
            storm.send("subscribe", subscriptions=[{"id": 100 + i, "channelId": cid}])
            storm.send("unsubscribe", subscriptionIds=[100 + i])
        storm.close()
        for _ in range(50):
            Client(port).close()
        n = len(watcher.data)
        watcher.pump(lambda: len(watcher.data) >= n + 50)  # still served
    finally:
        watcher.close()
    assert g.proc.poll() is None


def test_the_live_view_binds_this_machine_only_by_default(live_graph):
    _g, port, _probe, _seen = live_graph
    listening = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = open(table).read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, state = row.split()[1], row.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:  # LISTEN
                listening.append(addr)
    assert listening == ["0100007F"], listening  # 127.0.0.1 only


def test_in_lockstep_the_plant_time_is_the_clients_time_and_every_log_time():
    """Time capability: the binary time frames (0x02 | u64 ns) carry /clock; a measurement's log time is
    the plant time of its own stamp."""
    g = Graph("--lockstep", "--duration", "60", "--live", "0", domain=BASE_DOMAIN + 1)
    try:
        port = _port(g)
        _settled(port, ("/heli/joint_states", "/clock"))
        c = Client(port)
        times = []
        try:
            c.pump(lambda: "/heli/joint_states" in c.channels)
            c.send("subscribe", subscriptions=[{"id": 3, "channelId": c.channels["/heli/joint_states"]["id"]}])
            end = time.monotonic() + 30
            while len(times) < 5 or len(c.data) < 20:
                assert time.monotonic() < end, (times, len(c.data))
                m = c.ws.recv(timeout=10)
                if isinstance(m, bytes) and m[0] == 0x02:
                    times.append(struct.unpack_from("<Q", m, 1)[0])
                elif isinstance(m, bytes) and m[0] == 0x01:
                    sub, ts = struct.unpack_from("<IQ", m, 1)
                    c.data.append((sub, ts, m[13:]))
        finally:
            c.close()
    finally:
        g.stop()
    assert times == sorted(times) and 0 < times[-1] < 60e9  # plant time, not the wall clock's 1.8e18
    for _sub, ts, payload in c.data:
        sec, nsec = struct.unpack_from("<iI", payload, 4)  # JointState starts with its header stamp
        assert ts == sec * 1_000_000_000 + nsec


def test_a_node_that_stops_answering_is_left_out_of_the_parameters_until_it_answers_again():
    """foxglove_bridge's most reported parameter problem: one stalled node must not break the panel."""
    domain = BASE_DOMAIN + 1
    quant = NodeProc("heli_control.quantizer_node", domain=domain)
    ctrl = NodeProc("heli_control.controller_node", domain=domain)
    live = NodeProc("heli_foxglove.live_node", "-p", "port:=0", "-p", "parameter_timeout:=0.5", "-p",
                    "parameter_refresh:=0.5", domain=domain)
    c = None

    def names(tag):
        c.send("getParameters", parameterNames=[], id=tag)
        c.pump(lambda: c.reply("parameterValues", tag) is not None)
        return {p["name"].split(".")[0] for p in c.reply("parameterValues", tag)["parameters"]}

    try:
        c = Client(_port(live))
        end = time.monotonic() + 60
        while names(f"a{time.monotonic()}") != {"heli_quantizer", "heli_controller"}:
            assert time.monotonic() < end
            time.sleep(0.2)
        quant.proc.send_signal(signal.SIGSTOP)
        live.wait_for("heli_quantizer did not answer", timeout=30)
        # an answer the quantizer sent just before it stopped may still arrive once after the timeout (a loaded
        # host: three fresh-clone runs failed on it) and put it back until the next refresh times out: left out
        # within 30 s
        end = time.monotonic() + 30
        while names(f"s{time.monotonic()}") != {"heli_controller"}:
            assert time.monotonic() < end
            time.sleep(0.2)
        c.send("setParameters", parameters=[{"name": "heli_controller.k2", "value": [5.0, 5.0]}], id="set")
        c.pump(lambda: c.reply("parameterValues", "set") is not None)  # the others still answer
        assert c.reply("parameterValues", "set")["parameters"][0]["value"] == [5.0, 5.0]
        quant.proc.send_signal(signal.SIGCONT)
        live.wait_for("heli_quantizer answers again", timeout=30)
        # the same on the way back: a refresh asked while it was stopped may time out once after it answered
        end = time.monotonic() + 30
        while names(f"b{time.monotonic()}") != {"heli_quantizer", "heli_controller"}:
            assert time.monotonic() < end
            time.sleep(0.2)
    finally:
        quant.proc.send_signal(signal.SIGCONT)
        if c is not None:
            c.close()
        for p in (live, ctrl, quant):
            p.stop()


def test_a_client_that_never_reads_costs_bounded_memory_and_the_others_keep_receiving(live_graph):
    """A client subscribed to every channel that never reads: the SDK's per-client queue (``backlog``
    messages) drops its oldest, so the bridge's memory stays flat while the others keep receiving."""
    g, port, _probe, _seen = live_graph
    pid = next(p for p in g.children() if b"heli_foxglove.live_node" in open(f"/proc/{p}/cmdline", "rb").read())
    watcher = Client(port)
    # a small receive buffer from the start: the kernel's buffers fill in a moment, not after megabytes (a CI run
    # on a loaded machine waited 120 s when the buffer was shrunk after connecting)
    silent = Client(port, rcvbuf=4096)
    silent.pump(lambda: "/heli/joint_states" in silent.channels)
    silent.send("subscribe", subscriptions=[{"id": i + 1, "channelId": c["id"]}
                                            for i, c in enumerate(silent.channels.values())])
    try:
        watcher.pump(lambda: "/heli/joint_states" in watcher.channels)
        watcher.send("subscribe", subscriptions=[{"id": 1, "channelId": watcher.channels["/heli/joint_states"]["id"]}])
        watcher.pump(lambda: len(watcher.data) >= 10)
        rss = []
        for _ in range(5):
            time.sleep(2.0)
            rss.append(_rss_mib(pid))
            n = len(watcher.data)
            watcher.pump(lambda: len(watcher.data) >= n + 20)  # the others keep receiving
        # the SDK's report, in the node's log (and /diagnostics): once the kernel's socket buffers (up to a few
        # MB at ~0.3 MB/s here) and the client's queue are full -- seconds, longer on a loaded machine
        g.wait_for("outbox for client", timeout=120)
    finally:
        watcher.close()
        silent.close()
    # 10 s of 2500 messages/s never read would be ~2.5 MB of payload and far more queued: the queue is bounded
    assert max(rss[1:]) - rss[1] < 8.0, rss


def _rss_mib(pid: int) -> float:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for {pid}")


def test_the_shipped_layout_is_the_one_built_from_the_graph_s_facts():
    """config/foxglove_layout.json is heli_bringup.foxglove_layout's (rebuild: python -m
    heli_bringup.foxglove_layout); each plotted path names a graph topic and a field its messages have."""
    from heli_bringup.foxglove_layout import LAYOUT_FILE, layout, text
    from heli_control.controllers import internal_labels
    from heli_msgs_py.interface import TOPICS
    from rosutil import ROOT

    assert (ROOT / "config" / LAYOUT_FILE).read_text(encoding="utf-8") == text()
    n_state = len(internal_labels("irlc"))
    fields = {TOPICS["joint_states"]: ("position", 2), TOPICS["reference"]: ("position", 2),
              TOPICS["voltage_command"]: ("data", 2), TOPICS["voltage_quantized"]: ("data", 2),
              TOPICS["controller_state"]: ("data", n_state)}
    panels = layout()["configById"]
    paths = [p["value"] for cfg in panels.values() for p in cfg.get("paths", [])]
    assert len(paths) == 14  # x, x_d, u, H(u) per axis; z1 per axis; two estimates; two norms
    for path in paths:
        m = re.fullmatch(r"(/[\w/]+)\.(\w+)\[(\d+)\]", path)
        assert m and m.group(1) in fields, path
        name, n = fields[m.group(1)]
        assert m.group(2) == name and int(m.group(3)) < n, path
    assert {k.split("!")[0] for k in panels} == {"Plot", "DiagnosticSummary", "Parameters", "3D"}
    three_d = panels["3D!aero2"]
    assert three_d["followTf"] == "world" and set(three_d["topics"]) == {"/heli/3d/scene", "/heli/3d/transforms"}


def test_replay_with_live_serves_the_bag_s_topics(tmp_path):
    """``heli replay BAG --live``: the replayed measurements reach a Foxglove client, bytes as recorded."""
    from rclpy.serialization import serialize_message

    from heli_bag.storage import BagWriter
    from heli_msgs_py.interface import TOPICS, fill_joint_state, make_joint_state
    from rosutil import Proc

    w = BagWriter(tmp_path / "bag")
    topic = w.add_topic(TOPICS["joint_states"], "sensor_msgs/msg/JointState", [])
    sent = {}
    for k in range(200):
        data = serialize_message(fill_joint_state(make_joint_state(), k * 2_000_000, (0.001 * k, 0.0), (0.0, 0.0)))
        w.write(topic, 10**9 + k * 2_000_000, 10**9 + k * 2_000_000, data)
        sent[data] = k
    w.close()
    replay = Proc([sys.executable, "-m", "heli_bringup", "replay", str(tmp_path / "bag"), "--loop", "--live", "0",
                   "--wait-for-subscribers", "5"], domain=BASE_DOMAIN + 1)
    try:
        port = _port(replay)
        for attempt in range(3):
            # foxglove-sdk 0.30.3: a channel created while a client registers can be advertised to that client
            # and still be unknown to its session (the subscribe answered by the status "Unknown channel ID: 1";
            # 1 run in ~25 here, and a fresh-clone run): the replay's topics appear right as the client
            # connects, so reconnect, as the Foxglove app's user would
            c = Client(port)
            try:
                c.pump(lambda: TOPICS["joint_states"] in c.channels)
                c.send("subscribe", subscriptions=[{"id": 2, "channelId": c.channels[TOPICS["joint_states"]]["id"]}])
                c.pump(lambda: len(c.data) >= 20 or c.reply("status") is not None)
            finally:
                c.close()
            if len(c.data) >= 20:
                break
            assert attempt < 2 and "unknown channel" in c.reply("status")["message"].lower(), c.ops
    finally:
        replay.stop()
    assert all(payload in sent for _sub, _ts, payload in c.data)  # the recorded bytes, untouched
    assert "live view on ws://127.0.0.1:<any free port" in replay.output()


def test_the_live_view_never_arms_the_driver():
    """``heli_driver.lifecycle_state`` is shown in the panel but a set is refused with the reason, no service
    called (the node has no ChangeState client)."""
    import foxglove
    import rclpy
    from rclpy.parameter import Parameter

    from heli_foxglove.live_node import LiveNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=BASE_DOMAIN + 1)
    node = LiveNode(context=ctx, parameter_overrides=[Parameter("port", value=0)])
    try:
        node._params["heli_driver"] = {"lifecycle_state": ("inactive", Parameter.Type.STRING)}
        got = node.set_parameters([foxglove.Parameter("heli_driver.lifecycle_state", value="active")])
        assert [(p.name, p.get_value()) for p in got] == [("heli_driver.lifecycle_state", "inactive")]
        assert node.refused == 1 and node.sets == 1
        assert not any("change_state" in name for name, _types in node.get_client_names_and_types_by_node(
            node.get_name(), node.get_namespace()))
    finally:
        node.on_exit()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
