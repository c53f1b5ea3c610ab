"""Live changes and bad input on a running real-time graph, and a second graph in its domain (the realtime tier:
these judge a real-time graph's own figures -- no rejection, |z1| -- so they run with nothing beside them on two
cores; next to three parallel workers a graph rejected 580 late measurements and drifted to |z1| 0.96 rad)."""

import math
import re
import time

import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from conftest import BASE_DOMAIN
from rosutil import Graph, RosProbe


def _double_array(name, values):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                                                     double_array_value=list(values)))


def _double(name, value):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))


def _integer_array(name, values):
    return Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_INTEGER_ARRAY,
                                                     integer_array_value=list(values)))


def _set(t, node, *params):
    client = t.node.create_client(SetParameters, f"/{node}/set_parameters")
    return t.call(client, SetParameters.Request(parameters=list(params))).results


def _get(t, node, *names):
    client = t.node.create_client(GetParameters, f"/{node}/get_parameters")
    return t.call(client, GetParameters.Request(names=list(names))).values


def _store_by_stamp(store):
    """A JointState callback keeping ``store[stamp] = (position, velocity)``."""
    from heli_msgs_py.interface import read_joint_state

    def cb(msg):
        ns, pos, vel = read_joint_state(msg)
        store[ns] = (pos, vel)

    return cb


@pytest.fixture(scope="module")
def realtime_graph():
    g = Graph("--realtime", "--duration", "120", domain=BASE_DOMAIN + 1)
    try:
        g.wait_for("starting (real time", timeout=60)
        yield g
    finally:
        g.stop()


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
        reached = lambda d: int(d["fresh"]) + int(d["unexpected_commands"])  # noqa: E731  answers in time or late
        steps0, reached0, answered0 = (int(diag["heli_sim"]["steps"]), reached(diag["heli_sim"]),
                                       int(diag["heli_controller"]["steps"]))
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
        # still stepping, and the loop still closes: the controller answers, and its answers reach the plant
        # (in time or late: how many in time is the machine's load, not this test's point; 78 % stale next to
        # a CPU hog)
        assert int(sim["steps"]) > steps0 + 500 and int(ctrl["steps"]) > answered0 + 500
        assert reached(sim) > reached0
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
        assert float(after["rms_z1_pitch_1s"]) < 0.05  # rms |z1| of the genuine measurements, not 1e300
        nan_cmds = "rejected[/heli/voltage_command:non_finite]"
        assert diag["heli_quantizer"].get(nan_cmds) == quant_before.get(nan_cmds)  # no NaN command went out
    finally:
        t.close()
    assert re.search(r"WARNING: foreign publisher on the loop: .*stray_pub publishing /heli/joint_states",
                     realtime_graph.output()), realtime_graph.output()[-3000:]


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


def test_live_k1_and_delta_change_the_following_steps(realtime_graph):
    """ros2 param set heli_controller k1 / heli_quantizer delta: the next steps use the new values."""
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from heli_control.controllers import internal_labels
    from heli_msgs_py.interface import MONITOR_QOS, QUANTIZED, TOPICS, ArrayLayout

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
        # changes a loaded real-time loop stays calm under (k1 = 20 with delta = 0.2 once ran the graph away)
        k1_new, delta_new = 12.0, 0.1
        res = _set(t, "heli_controller", _double_array("k1", [k1_new, k1_new]))
        assert res[0].successful, res[0].reason
        n_changed = len(states)
        n_quant_before = len(quant)
        res = _set(t, "heli_quantizer", _double("delta", delta_new))
        assert res[0].successful, res[0].reason
        n_quant = len(quant)
        # the probe may lag the graph (it takes every message of four 500 Hz topics): wait until it has ~1 s of
        # each stream from after the change, not a fixed time
        # (the steps after the change whose measurement and reference the probe also has: on a loaded machine
        # its keep-last readers can drop some)
        end = time.monotonic() + 30.0
        while (len([s for s in states[n_changed:] if s[1] in js and s[1] in ref]) < 500
               or len(quant) < n_quant + 500) and time.monotonic() < end:
            time.sleep(0.1)

        def z2_matches(k1, values, ns):
            (pos, vel), (xd, xd_dot) = js[ns], ref[ns]
            z1 = np.subtract(pos, xd)
            z2 = np.subtract(vel, -k1 * z1 + xd_dot)
            return np.allclose(values[2:4], z2, atol=1e-9)

        # the switch is found in the data: every step uses k1 = 10 up to one step and the new k1 from the next on
        joined = sorted((ns, v) for v, ns in states if ns in js and ns in ref)
        # a step with z1 = 0 (the run's first steps: x(0) = x_d(0) = 0) fits either gain: it says nothing
        fits = [(z2_matches(10.0, v, ns), z2_matches(k1_new, v, ns)) for ns, v in joined]
        assert all(a or b for a, b in fits)
        uses = [k1_new if b else 10.0 for a, b in fits if a != b]
        switch = uses.index(k1_new)
        assert switch >= 50 and len(uses) - switch >= 50 and set(uses[switch:]) == {k1_new}, (switch, len(uses))
        assert n_before <= n_changed
        # the levels of delta are u_min * ((1 + delta) / (1 - delta))^(i-1) and their (1 + delta) multiples
        rho = (1 - delta_new) / (1 + delta_new)
        def in_new_set(y):
            if y == 0.0:
                return True
            for base in (abs(y), abs(y) / (1 + delta_new)):
                i = 1 + math.log(base / 0.6) / math.log(1 / rho)
                if abs(i - round(i)) < 1e-6:
                    return True
            return False
        ordered = [h for _, h in sorted((ns, h) for h, ns in quant)]  # by stamp: the probe may lag
        old = [i for i, h in enumerate(ordered) if not all(in_new_set(v) for v in h)]
        assert old, "no output of the old quantizer recorded"
        assert len(ordered) - (old[-1] + 1) > 100  # from one step on, every output is a level of the new delta
        assert n_quant_before <= n_quant
    finally:
        # the graph is shared by this module's tests: put back what this test changed (the last of them, for
        # the same reason: left at k1 = 20 and delta = 0.2, under load a fresh-clone run's graph ran away to
        # |pitch| = 2.8 rad, and the tests after this one failed on a plant out of range)
        try:
            for (node, name), value in saved.items():
                assert _set(t, node, Parameter(name=name, value=value))[0].successful
        finally:
            t.close()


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
