"""The ROS 2 graph through the orchestrator: lockstep = batch, live parameters, failures, bad input."""

import os
import signal
import time

import numpy as np
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters

from conftest import BASE_DOMAIN
from heli_bringup.from_messages import trajectory_from_bag
from heli_control.experiment import Scenario, run
from rosutil import Graph, RosProbe


def _graph_vs_batch(case, duration, composed, bag):
    """Run the graph in lockstep through the orchestrator, recorded, and the batch; return both trajectories."""
    from heli_bringup.orchestrate import RunOptions, run_graph

    code = run_graph(RunOptions(case=case, controller="irlc", duration=duration, lockstep=True, composed=composed,
                                record=str(bag), timeout=120.0))
    assert code == 0
    return trajectory_from_bag(bag), run("irlc", Scenario(case=case, duration=duration))


def test_lockstep_graph_equals_batch(tmp_path):
    """Separate processes in lockstep give the batch trajectory (states equal within 1e-9)."""
    graph, batch = _graph_vs_batch(2, 2.0, composed=False, bag=tmp_path / "bag")
    assert len(graph.t) == len(batch.t) == 1001
    np.testing.assert_allclose(graph.t, batch.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(graph.x, batch.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(graph.u, batch.u, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(graph.h, batch.h)


def test_killed_node_stops_the_graph_nonzero_and_nothing_left():
    g = Graph("--realtime", "--duration", "120", domain=BASE_DOMAIN + 2)
    try:
        g.wait_for("starting (real time", timeout=60)
        kids = g.children()
        assert len(kids) == 3
        ctrl = [pid for pid in kids if "controller_node" in open(f"/proc/{pid}/cmdline").read()]
        assert len(ctrl) == 1
        os.kill(ctrl[0], signal.SIGKILL)
        code = g.proc.wait(60)
    finally:
        g.stop()
    assert code != 0
    assert "node heli_controller exited with code -9" in g.output()
    for pid in kids:
        assert not os.path.exists(f"/proc/{pid}") or "zombie" in open(f"/proc/{pid}/status").read().lower()


def test_sigterm_stops_in_order_and_exits_cleanly():
    g = Graph("--realtime", "--duration", "120", domain=BASE_DOMAIN + 2)
    try:
        g.wait_for("starting (real time", timeout=60)
        kids = g.children()
        g.proc.send_signal(signal.SIGTERM)
        code = g.proc.wait(60)
    finally:
        g.stop()
    assert code == 143 and "SIGTERM received" in g.output()
    assert all(not os.path.exists(f"/proc/{pid}") for pid in kids)


def test_composed_lockstep_equals_batch(tmp_path):
    """Composed, the loop runs over the intra-process bus and the recorder (another process) still
    gets every message over DDS."""
    from heli_bag.counts import counts_of_bag
    from heli_msgs_py.interface import LOOP_TOPICS, TOPICS

    graph, batch = _graph_vs_batch(1, 1.0, composed=True, bag=tmp_path / "bag")
    assert len(graph.t) == len(batch.t) == 501
    np.testing.assert_allclose(graph.x, batch.x, rtol=0, atol=1e-9)
    counts = counts_of_bag(tmp_path / "bag")
    for key in ("joint_states", "clock") + LOOP_TOPICS:
        assert counts[TOPICS[key]][1] == counts[TOPICS[key]][0] >= 501, (key, counts[TOPICS[key]])


def test_config_yaml_matches_the_parameter_specs():
    """config/*.yaml carries every declared parameter with the spec's default (batch = graph)."""
    import yaml

    from heli_control.controller_params import controller_specs
    from heli_control.quantizer_node import quantizer_specs
    from heli_sim.sim_node import sim_specs

    root = os.path.join(os.path.dirname(__file__), "..", "config")
    for node, fname, specs in (("heli_controller", "controller.yaml", controller_specs()),
                               ("heli_quantizer", "quantizer.yaml", quantizer_specs()),
                               ("heli_sim", "sim.yaml", sim_specs())):
        with open(os.path.join(root, fname)) as f:
            params = yaml.safe_load(f)[node]["ros__parameters"]
        assert set(params) == {s.name for s in specs}
        for s in specs:
            value = tuple(params[s.name]) if isinstance(s.default, tuple) else params[s.name]
            assert value == s.default and type(value) is type(s.default), s.name


def test_hardware_yaml_matches_the_driver_spec_and_the_controller_limits():
    """config/hardware.yaml: every driver parameter at its spec default; the controller's and the
    quantizer's voltage limits equal to the driver's clamp; only declared parameters overridden."""
    import yaml

    from heli_control.controller_params import controller_specs
    from heli_control.quantizer_node import quantizer_specs
    from heli_driver.driver_node import driver_specs

    with open(os.path.join(os.path.dirname(__file__), "..", "config", "hardware.yaml")) as f:
        doc = yaml.safe_load(f)
    drv = doc["heli_driver"]["ros__parameters"]
    specs = driver_specs()
    assert set(drv) == {s.name for s in specs}
    for s in specs:
        value = tuple(drv[s.name]) if isinstance(s.default, tuple) else drv[s.name]
        assert value == s.default and type(value) is type(s.default), s.name
    ctl, qnt = doc["heli_controller"]["ros__parameters"], doc["heli_quantizer"]["ros__parameters"]
    assert set(ctl) <= {s.name for s in controller_specs()} and set(qnt) <= {s.name for s in quantizer_specs()}
    assert ctl["voltage_limit"] == qnt["limit"] == drv["voltage_limit"] == 18.0
    assert ctl["preset"] == "aero2"


def test_real_time_takes_its_first_step_with_the_first_answer():
    """The plant publishes x(0) and steps only once its answer has arrived (here 0.5 s later), then runs its
    1 s of plant time."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import CONTROL_QOS, QUANTIZED, RECORD_QOS, TOPICS, read_joint_state
    from rosutil import NodeProc

    probe = RosProbe("first_answer_probe", domain=BASE_DOMAIN)
    pub = probe.node.create_publisher(Float64MultiArray, TOPICS["voltage_quantized"], CONTROL_QOS)
    seen, answered_first = [], []
    out = QUANTIZED.make()

    def on_js(msg):
        ns = read_joint_state(msg)[0]
        seen.append((time.monotonic(), ns))
        if ns > 0:
            pub.publish(QUANTIZED.fill(out, [0.0, 0.0], ns))

    # keep-all, as the recorder: a keep-last reader on a loaded machine loses measurements it then cannot count
    probe.node.create_subscription(JointState, TOPICS["joint_states"], on_js, RECORD_QOS)
    sim = NodeProc("heli_sim.sim_node", "-p", "duration:=1.0", "-p", "resend_timeout:=5.0", domain=BASE_DOMAIN)
    try:
        end = time.monotonic() + 30
        while not seen and time.monotonic() < end:
            time.sleep(0.01)
        assert seen and seen[0][1] == 0, seen[:3]
        time.sleep(0.5)
        assert [ns for _, ns in seen] == [0]  # no step while x(0) is unanswered
        answered_first.append(time.monotonic())
        pub.publish(QUANTIZED.fill(out, [0.0, 0.0], 0))
        code = sim.proc.wait(30)
    finally:
        if sim.proc.poll() is None:
            sim.stop()
        probe.close()
    assert code == 0, sim.output()[-2000:]
    later = [t for t, ns in seen if ns > 0]
    assert len(later) == 500 and min(later) > answered_first[0]


def test_the_plant_starts_once_every_known_reader_has_matched_it():
    """A reader the graph announces but the plant's writer has not matched (here never: a transient-local
    /clock reader against the volatile writer) holds the start for MATCH_WAIT, then is named; a recorder's
    reader matched late this way lost a lockstep run's first 428 /clock messages."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import CONTROL_QOS, QUANTIZED, RECORD_QOS, TOPICS, read_joint_state
    from heli_nodekit.intra import MATCH_WAIT
    from rosutil import NodeProc

    probe = RosProbe("late_reader_probe", domain=BASE_DOMAIN)
    pub = probe.node.create_publisher(Float64MultiArray, TOPICS["voltage_quantized"], CONTROL_QOS)
    seen = []
    out = QUANTIZED.make()

    def on_js(msg):
        ns = read_joint_state(msg)[0]
        seen.append(time.monotonic())
        pub.publish(QUANTIZED.fill(out, [0.0, 0.0], ns))  # lockstep: answer every measurement

    probe.node.create_subscription(JointState, TOPICS["joint_states"], on_js, RECORD_QOS)
    probe.node.create_subscription(Clock, TOPICS["clock"], lambda m: None, QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    sim = NodeProc("heli_sim.sim_node", "-p", "lockstep:=true", "-p", "duration:=0.02", domain=BASE_DOMAIN)
    try:
        sim.wait_for("not matched after", timeout=60)
        warned = time.monotonic()
        code = sim.proc.wait(30)
    finally:
        if sim.proc.poll() is None:
            sim.stop()
        probe.close()
    assert code == 0, sim.output()[-2000:]
    assert "readers on ['/clock'] not matched" in sim.output() and f"{MATCH_WAIT:g} s" in sim.output()
    assert len(seen) >= 11 and min(seen) > warned - 1.0  # nothing published while it waited (then 10 steps)


def test_lockstep_puts_only_the_recorder_on_sim_time(tmp_path):
    """Lockstep: the recorder runs on /clock; the controller and quantizer are driven by the measurements'
    stamps (docs/graph.md, "Timing modes") unless the user asks for sim time."""
    from heli_bringup.orchestrate import RunOptions, plan

    def args(opt):
        return {c.name: c.argv for c in plan(opt).children}

    kids = args(RunOptions(lockstep=True, record=str(tmp_path / "bag")))
    assert "use_sim_time:=true" in kids["heli_recorder"]
    assert not any("use_sim_time" in a for n in ("heli_controller", "heli_quantizer") for a in kids[n])
    asked = args(RunOptions(lockstep=True, sets=["heli_controller.use_sim_time=true"]))
    assert "use_sim_time:=true" in asked["heli_controller"]


def test_a_limit_change_waits_for_a_peer_of_its_graph_not_yet_discovered():
    """The controller's graph (expected_publishers) has a quantizer it has not heard from: raising the
    controller's voltage limit is refused until the quantizer's limit is known (a loaded machine discovers
    late; the rule must not pass for want of a value)."""
    from rosutil import NodeProc

    ctl = NodeProc("heli_control.controller_node", domain=BASE_DOMAIN)
    probe = RosProbe("limit_probe", domain=BASE_DOMAIN)
    try:
        client = probe.node.create_client(SetParameters, "/heli_controller/set_parameters")
        req = SetParameters.Request(parameters=[Parameter(name="voltage_limit", value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=1000.0))])
        result = probe.call(client, req, timeout=30.0, resend=2.0).results[0]  # refused each time: safe to repeat
        assert not result.successful and "heli_quantizer's limit is not known here yet" in result.reason, result
    finally:
        probe.close()
        ctl.stop()


_FINAL_REPORT_READER = """
import sys, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS
rclpy.init()
node = rclpy.create_node("final_report_reader")
def on(msg):
    for s in msg.status:
        final = any(kv.key == "final" and kv.value == "true" for kv in s.values)
        print("final report of" if final else "a report of", s.name, flush=True)
node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], on, DIAGNOSTICS_QOS)
print("reading", flush=True)
rclpy.spin(node)
"""


def test_a_node_on_its_way_out_waits_until_its_readers_have_its_final_report():
    """The final /diagnostics is reliable, and a message still in flight when the participant goes can be
    lost (a fresh-clone suite run's composed lockstep recording lacked heli_sim's final report: the process
    waited 0.1 s, not for the acknowledgement).  A reader that cannot acknowledge (stopped) holds the node's
    exit, up to ACK_WAIT, and gets the report when it runs again."""
    import sys

    from heli_nodekit.health import FINAL_KEY
    from heli_nodekit.runner import ACK_WAIT
    from rosutil import NodeProc, Proc

    assert FINAL_KEY == "final"
    reader = Proc([sys.executable, "-c", _FINAL_REPORT_READER], domain=BASE_DOMAIN)
    node = NodeProc("heli_control.quantizer_node", domain=BASE_DOMAIN)
    try:
        reader.wait_for("a report of heli_quantizer", timeout=60)  # matched: the periodic reports arrive
        reader.proc.send_signal(signal.SIGSTOP)
        node.proc.send_signal(signal.SIGINT)
        time.sleep(1.0)
        alive_while_stopped = node.proc.poll() is None
        reader.proc.send_signal(signal.SIGCONT)
        code = node.proc.wait(30)
        reader.wait_for("final report of heli_quantizer", timeout=30)
    finally:
        reader.proc.send_signal(signal.SIGCONT)
        node.stop()
        reader.stop()
    assert ACK_WAIT > 1.0 and alive_while_stopped and code == 0, node.output()
