"""The ROS 2 graph through the orchestrator: lockstep = batch, live parameters, failures, bad input."""

import math
import os
import re
import signal
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from heli_control.experiment import Scenario, run
from heli_bringup.from_messages import trajectory_from_bag
from conftest import BASE_DOMAIN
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


def _double_array(name, values):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                                     double_array_value=list(values)))


def _double(name, value):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))


def _integer_array(name, values):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER_ARRAY,
                                                     integer_array_value=list(values)))


@pytest.fixture(scope="module")
def realtime_graph():
    g = Graph("--realtime", "--duration", "120", domain=BASE_DOMAIN + 1)
    try:
        g.wait_for("starting (real time", timeout=60)
        yield g
    finally:
        g.stop()


def _set(t, node, *params):
    client = t.node.create_client(SetParameters, f"/{node}/set_parameters")
    return t.call(client, SetParameters.Request(parameters=list(params))).results


def _get(t, node, *names):
    client = t.node.create_client(GetParameters, f"/{node}/get_parameters")
    return t.call(client, GetParameters.Request(names=list(names))).values


def test_live_k1_and_delta_change_the_following_steps(realtime_graph):
    """ros2 param set heli_controller k1 / heli_quantizer delta: the next steps use the new values."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import MONITOR_QOS, QUANTIZED, TOPICS, ArrayLayout
    from heli_control.controllers import internal_labels

    t = RosProbe("test_live_params", domain=realtime_graph.domain)
    saved = {}  # (node, parameter): its value before this test
    try:
        state_layout = ArrayLayout(internal_labels("irlc"))
        js, ref, states, quant = {}, {}, [], []
        t.node.create_subscription(JointState, TOPICS["joint_states"], _store_by_stamp(js), MONITOR_QOS)
        t.node.create_subscription(JointState, TOPICS["reference"], _store_by_stamp(ref), MONITOR_QOS)
        t.node.create_subscription(Float64MultiArray, TOPICS["controller_state"],
                                   lambda m: states.append(state_layout.read(m)), MONITOR_QOS)
        t.node.create_subscription(Float64MultiArray, TOPICS["voltage_quantized"],
                                   lambda m: quant.append(QUANTIZED.read(m)), MONITOR_QOS)
        end = time.monotonic() + 20.0  # discovery of this probe can take seconds on a loaded machine
        # every topic matched: one publisher can match this probe seconds after another did (a fresh-clone run
        # got two quantizer outputs in all)
        while (len([s for s in states if s[1] in js and s[1] in ref]) < 200 or len(quant) < 200) \
                and time.monotonic() < end:
            time.sleep(0.05)
        n_before = len(states)
        saved.update({key: _get(t, *key)[0] for key in (("heli_controller", "k1"), ("heli_quantizer", "delta"))})
        res = _set(t, "heli_controller", _double_array("k1", [20.0, 20.0]))
        assert res[0].successful, res[0].reason
        n_changed = len(states)
        n_quant_before = len(quant)
        res = _set(t, "heli_quantizer", _double("delta", 0.2))
        assert res[0].successful, res[0].reason
        n_quant = len(quant)
        time.sleep(1.0)

        def z2_matches(k1, values, ns):
            (pos, vel), (xd, xd_dot) = js[ns], ref[ns]
            z1 = np.subtract(pos, xd)
            z2 = np.subtract(vel, -k1 * z1 + xd_dot)
            return np.allclose(values[2:4], z2, atol=1e-9)

        # the probe may lag the graph (it takes every message of four 500 Hz topics), so the switch is
        # found in the data: every step uses k1 = 10 up to one step and k1 = 20 from the next on
        joined = sorted((ns, v) for v, ns in states if ns in js and ns in ref)
        # a step with z1 = 0 (the run's first steps: x(0) = x_d(0) = 0) fits either gain: it says nothing
        fits = [(z2_matches(10.0, v, ns), z2_matches(20.0, v, ns)) for ns, v in joined]
        assert all(a or b for a, b in fits)
        uses = [20.0 if b else 10.0 for a, b in fits if a != b]
        switch = uses.index(20.0)
        assert switch >= 50 and len(uses) - switch >= 50 and set(uses[switch:]) == {20.0}, (switch, len(uses))
        assert n_before <= n_changed
        # with delta = 0.2 the levels are u_min * (1.2/0.8)^(i-1) and their (1+delta) multiples
        rho = 0.8 / 1.2
        def in_new_set(y):
            if y == 0.0:
                return True
            for base in (abs(y), abs(y) / 1.2):
                i = 1 + math.log(base / 0.6) / math.log(1 / rho)
                if abs(i - round(i)) < 1e-6:
                    return True
            return False
        ordered = [h for _, h in sorted((ns, h) for h, ns in quant)]  # by stamp: the probe may lag
        old = [i for i, h in enumerate(ordered) if not all(in_new_set(v) for v in h)]
        assert old, "no output of the old quantizer recorded"
        assert len(ordered) - (old[-1] + 1) > 100  # from one step on, every output is a level of delta = 0.2
        assert n_quant_before <= n_quant
    finally:
        # the graph is shared by this module's tests: put back what this test changed (left at k1 = 20 and
        # delta = 0.2, a fresh-clone run's real-time graph later ran away to |pitch| = 2.8 rad, and the tests
        # after this one failed on a plant out of range)
        try:
            for (node, name), value in saved.items():
                assert _set(t, node, Parameter(name=name, value=value))[0].successful
        finally:
            t.close()


def _store_by_stamp(store):
    """A JointState callback keeping ``store[stamp] = (position, velocity)``."""
    from heli_msgs_py.interface import read_joint_state

    def cb(msg):
        ns, pos, vel = read_joint_state(msg)
        store[ns] = (pos, vel)

    return cb


@pytest.mark.parametrize("node, param, reason", [
    ("heli_controller", _double_array("k1", [-1.0, 10.0]), "k1"),
    ("heli_controller", _double_array("kc", [0.368]), "kc"),
    ("heli_controller", _double("discount", 1.5), "discount"),
    ("heli_controller", _integer_array("actor_counts", [2, 2, 2, 2, 2, 2]), "read-only"),
    ("heli_quantizer", _double("delta", 1.5), "delta"),
    ("heli_quantizer", _double("u_min", -0.1), "u_min"),
])
def test_bad_values_refused_with_reason_node_unchanged(realtime_graph, node, param, reason):
    t = RosProbe("test_bad_params", domain=realtime_graph.domain)
    try:
        before = _get(t, node, param.name)[0]
        res = _set(t, node, param)
        assert not res[0].successful
        assert reason in res[0].reason
        after = _get(t, node, param.name)[0]
        assert after == before
    finally:
        t.close()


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


def test_malformed_messages_rejected_counted_nodes_keep_answering(realtime_graph):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import CONTROL_QOS, DIAGNOSTICS_QOS, TOPICS

    t = RosProbe("test_malformed", domain=realtime_graph.domain)
    try:
        diag = {}
        t.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"],
                                   lambda m: diag.update({s.name: {kv.key: kv.value for kv in s.values}
                                                          for s in m.status}), DIAGNOSTICS_QOS)
        pub_js = t.node.create_publisher(JointState, TOPICS["joint_states"], CONTROL_QOS)
        pub_cmd = t.node.create_publisher(Float64MultiArray, TOPICS["voltage_command"], CONTROL_QOS)
        pub_q = t.node.create_publisher(Float64MultiArray, TOPICS["voltage_quantized"], CONTROL_QOS)
        end = time.monotonic() + 10
        while not all(k in diag for k in ("heli_sim", "heli_controller", "heli_quantizer")):
            assert time.monotonic() < end, diag.keys()
            time.sleep(0.1)
        while min(p.get_subscription_count() for p in (pub_js, pub_cmd, pub_q)) < 1:
            time.sleep(0.05)
        time.sleep(1.0)  # matched on our side; give the readers time to match us too
        steps0 = int(diag["heli_sim"]["steps"])
        bad_js = [JointState(name=["pitch", "roll"], position=[0.0, 0.0], velocity=[0.0, 0.0]),
                  JointState(name=["pitch", "yaw"], position=[math.nan, 0.0], velocity=[0.0, 0.0]),
                  JointState(name=["pitch", "yaw"], position=[0.0], velocity=[0.0, 0.0]),
                  JointState(name=["pitch", "yaw"], position=[0.0, 0.0], velocity=[0.0, 0.0])]  # stamp 0: not believed
        bad_arrays = [Float64MultiArray(data=[1.0, 2.0]), Float64MultiArray(data=[math.inf, 0.0, 0.0, 0.0]),
                      Float64MultiArray(data=[1.0, 1.0, -5.0, 0.5])]
        for m in bad_js:
            pub_js.publish(m)
            time.sleep(0.05)
        for m in bad_arrays:
            pub_cmd.publish(m)
            pub_q.publish(m)
            time.sleep(0.05)
        time.sleep(2.5)  # two diagnostics periods
        ctrl, quant, sim = diag["heli_controller"], diag["heli_quantizer"], diag["heli_sim"]
        assert int(ctrl["rejected_total"]) == 4, str(ctrl)
        for reason in ("unknown_joints", "non_finite", "wrong_length", "stamp_unconfirmed"):
            assert int(ctrl[f"rejected[/heli/joint_states:{reason}]"]) == 1
        # the probe's publishers are not the graph's: each loop node names it
        assert ctrl["foreign_publishers"] == "test_malformed on /heli/joint_states", ctrl
        assert quant["foreign_publishers"] == "test_malformed on /heli/voltage_command", quant
        assert sim["foreign_publishers"] == "test_malformed on /heli/voltage_quantized", sim
        assert int(quant["rejected_total"]) == 3
        assert int(sim["rejected_total"]) == 3
        assert int(sim["steps"]) > steps0 + 500  # still stepping, the loop still closes
        assert float(sim["stale_fraction"]) < 0.5
        assert _get(t, "heli_controller", "controller")[0].string_value == "irlc"  # services answer
    finally:
        t.close()


def test_stray_messages_cost_at_most_themselves(realtime_graph):
    """``ros2 topic pub --times 3 -r 5 /heli/joint_states ...`` with absurd values and a future stamp, then
    the same with values in range: each stray is rejected (out_of_range, stamp_unconfirmed), nothing
    non-finite is published, and the genuine measurements go on being answered."""
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState

    from heli_msgs_py.interface import CONTROL_QOS, DIAGNOSTICS_QOS, TOPICS

    t = RosProbe("stray_pub", domain=realtime_graph.domain)
    try:
        diag = {}
        t.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"],
                                   lambda m: diag.update({s.name: {kv.key: kv.value for kv in s.values}
                                                          for s in m.status}), DIAGNOSTICS_QOS)
        pub = t.node.create_publisher(JointState, TOPICS["joint_states"], CONTROL_QOS)
        end = time.monotonic() + 20
        while pub.get_subscription_count() < 1 or not {"heli_controller", "heli_quantizer"} <= set(diag):
            assert time.monotonic() < end, diag.keys()
            time.sleep(0.05)
        time.sleep(1.2)
        before, quant_before = dict(diag["heli_controller"]), dict(diag["heli_quantizer"])
        stray = JointState(name=["pitch", "yaw"], position=[1.0e300, -1.0e300], velocity=[1.0e300, 0.0])
        stray.header.stamp.sec = 1000
        calm = JointState(name=["pitch", "yaw"], position=[0.1, 0.0], velocity=[0.0, 0.0])
        calm.header.stamp.sec = 1000
        for msg in (stray, stray, stray, calm, calm, calm):
            pub.publish(msg)
            time.sleep(0.2)  # -r 5
        time.sleep(2.5)
        after = diag["heli_controller"]
        key = "rejected[/heli/joint_states:{}]"
        delta = lambda k: int(after.get(key.format(k), 0)) - int(before.get(key.format(k), 0))  # noqa: E731
        assert delta("out_of_range") == 3 and delta("stamp_unconfirmed") == 3, after
        assert int(after["steps"]) > int(before["steps"]) + 500  # the genuine stream is still answered
        assert after["nonfinite_steps"] == "0" and after["restarts"] == before["restarts"]
        assert float(after["abs_z1_pitch"]) < 0.05  # |z1| of the genuine measurements, not 1e300
        nan_cmds = "rejected[/heli/voltage_command:non_finite]"
        assert diag["heli_quantizer"].get(nan_cmds) == quant_before.get(nan_cmds)  # no NaN command went out
    finally:
        t.close()
    assert re.search(r"WARNING: foreign publisher on the loop: .*stray_pub publishing /heli/joint_states",
                     realtime_graph.output()), realtime_graph.output()[-3000:]


def test_composed_lockstep_equals_batch(tmp_path):
    """Composed, the loop runs over the intra-process bus and the recorder (another process) still
    gets every message over DDS."""
    from heli_msgs_py.counts import counts_of_bag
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

    from heli_control.controller_node import controller_specs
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

    from heli_control.controller_node import controller_specs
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


def test_switch_controller_live(realtime_graph):
    """controller := pd starts a PD controller at the next step (its state layout is z1, z2, saturated)."""
    from rcl_interfaces.msg import Parameter as P
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import MONITOR_QOS, TOPICS

    t = RosProbe("test_switch", domain=realtime_graph.domain)
    try:
        sizes = []
        t.node.create_subscription(Float64MultiArray, TOPICS["controller_state"],
                                   lambda m: sizes.append(len(m.data)), MONITOR_QOS)
        string = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value="pd")
        assert _set(t, "heli_controller", P(name="controller", value=string))[0].successful
        time.sleep(0.5)
        n = len(sizes)
        time.sleep(0.5)
        assert len(sizes) > n + 50 and set(sizes[n:]) == {5 + 2}
        string.string_value = "lqr"
        res = _set(t, "heli_controller", P(name="controller", value=string))[0]
        assert not res.successful and "controller" in res.reason
        string.string_value = "irlc"
        assert _set(t, "heli_controller", P(name="controller", value=string))[0].successful
    finally:
        t.close()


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


def test_lockstep_puts_only_the_recorder_on_sim_time(tmp_path):
    """Lockstep: the recorder runs on /clock; the controller and quantizer are driven by the measurements'
    stamps (README, "Timing modes") unless the user asks for sim time."""
    from heli_bringup.orchestrate import RunOptions, build_children

    def args(opt):
        return {c.name: c.argv for c in build_children(opt)}

    kids = args(RunOptions(lockstep=True, record=str(tmp_path / "bag")))
    assert "use_sim_time:=true" in kids["heli_recorder"]
    assert not any("use_sim_time" in a for n in ("heli_controller", "heli_quantizer") for a in kids[n])
    asked = args(RunOptions(lockstep=True, sets=["heli_controller.use_sim_time=true"]))
    assert "use_sim_time:=true" in asked["heli_controller"]


def test_a_second_graph_in_the_same_domain_is_refused():
    """Two graphs in one domain: the second refuses to start (exit 3), naming what it found and how to
    pick another domain; the first goes on, its nodes naming no foreign publisher."""
    from diagnostic_msgs.msg import DiagnosticArray

    from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS

    domain = BASE_DOMAIN + 2
    first = Graph("--realtime", "--duration", "60", domain=domain)
    try:
        first.wait_for("starting (real time", timeout=60)
        second = Graph("--lockstep", "--case", "1", "--duration", "10", domain=domain)
        code = second.proc.wait(60)
        out = second.output()
        assert code == 3, out
        assert "--domain N" in out and ("is in use: " in out or "foreign publisher" in out), out
        assert re.search(r"(node|publishing|publishers).*heli_(sim|controller|quantizer)", out), out
        t = RosProbe("second_graph_probe", domain=domain)
        try:
            diag = {}
            t.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"],
                                       lambda m: diag.update({s.name: {kv.key: kv.value for kv in s.values}
                                                              for s in m.status}), DIAGNOSTICS_QOS)
            end = time.monotonic() + 20  # discovery of this probe can take seconds
            while "heli_controller" not in diag:
                assert time.monotonic() < end, "no diagnostics from the first graph"
                time.sleep(0.05)
            assert diag["heli_controller"]["foreign_publishers"] == "-", diag["heli_controller"]
            assert diag["heli_controller"]["rejected_total"] == "0"
        finally:
            t.close()
        assert first.proc.poll() is None  # the first graph still runs
    finally:
        first.stop()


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
