"""Property tests of the nodes' trust boundary: every message callback fed generated messages (any
lengths, names, NaN/Inf/huge values, any stamps, in any order) and every parameter generated values
of any type.  No exception escapes, nothing non-finite is published, a refused parameter names
itself, and the loop keeps answering the genuine stream afterwards.

The nodes run in this process in their own Context, wired to an intra-process bus (as composed), so
what they publish is seen here message by message."""

from __future__ import annotations

import math

import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from heli_msgs_py.interface import COMMAND, QUANTIZED, TOPICS, fill_joint_state, make_joint_state
from heli_nodekit.intra import IntraProcessBus

T = 2_000_000
FLOATS = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, 1e300, -1e300, 0.1, -0.1, 1e-300])
NAMES = st.lists(st.sampled_from(["pitch", "yaw", "roll", "", "PITCH"]), max_size=3)
STAMPS = st.tuples(st.integers(-(2**31), 2**31 - 1), st.integers(0, 2**32 - 1))


def joint_states():
    return st.builds(lambda names, pos, vel, stamp: _js(names, pos, vel, stamp), NAMES,
                     st.lists(FLOATS, max_size=3), st.lists(FLOATS, max_size=3), STAMPS)


def _js(names, pos, vel, stamp):
    m = JointState(name=names, position=pos, velocity=vel)
    m.header.stamp.sec, m.header.stamp.nanosec = stamp
    return m


def arrays():
    return st.builds(lambda d: Float64MultiArray(data=d), st.lists(FLOATS, max_size=6))


def param_values():
    return (st.booleans() | st.integers(-(2**40), 2**40) | FLOATS | st.text(max_size=8)
            | st.lists(FLOATS, max_size=7) | st.lists(st.integers(-100, 100), max_size=7)
            | st.lists(st.booleans(), max_size=3) | st.lists(st.text(max_size=3), max_size=3))


@pytest.fixture(scope="module")
def loop():
    """Controller and quantizer on one bus; what they publish is captured."""
    from heli_control.controller_node import ControllerNode
    from heli_control.quantizer_node import QuantizerNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    bus = IntraProcessBus()
    ctrl = ControllerNode(bus=bus, context=ctx)
    quant = QuantizerNode(bus=bus, context=ctx)
    out = {"cmd": [], "quant": []}
    bus.subscribe(TOPICS["voltage_command"], lambda m: out["cmd"].append(list(m.data)))
    bus.subscribe(TOPICS["voltage_quantized"], lambda m: out["quant"].append(list(m.data)))
    state = {"k": 0}
    try:
        yield ctrl, quant, bus, out, state
    finally:
        ctrl.destroy_node()
        quant.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _genuine(ctrl, bus, state, n=20):
    """``n`` genuine measurements continuing the stream; returns their stamps."""
    stamps = []
    msg = make_joint_state()
    for _ in range(n):
        ns = state["k"] * T + 10**9  # the genuine plant started 1 s ago
        state["k"] += 1
        ctrl._on_joint_state(fill_joint_state(msg, ns, (0.01, -0.01), (0.0, 0.0)))
        bus.drain()
        stamps.append(ns)
    return stamps


def _all_finite(rows):
    return all(math.isfinite(v) for row in rows for v in row)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(strays=st.lists(joint_states(), max_size=6), commands=st.lists(arrays(), max_size=4))
def test_generated_messages_cost_at_most_themselves(loop, strays, commands):
    ctrl, quant, bus, out, state = loop
    _genuine(ctrl, bus, state, 3)
    for m in strays:  # between genuine measurements, in any order
        ctrl._on_joint_state(m)
        bus.drain()
        _genuine(ctrl, bus, state, 1)
    for m in commands:
        quant._on_command(m)
        bus.drain()
    out["cmd"].clear()
    out["quant"].clear()
    stamps = _genuine(ctrl, bus, state, 10)
    answered = {COMMAND.read(Float64MultiArray(data=row))[1] for row in out["cmd"]}
    assert set(stamps[-7:]) <= answered  # the genuine stream is answered again within a few steps
    assert _all_finite(out["cmd"]) and _all_finite(out["quant"])
    assert all(abs(v) <= 24.0 for row in out["quant"] for v in QUANTIZED.read(Float64MultiArray(data=row))[0])
    assert all(math.isfinite(v) for v in ctrl.ctrl.internals())


def _spec_names(node):
    return [n for n in node._parameters if n != "use_sim_time"]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_generated_parameter_values_are_applied_or_refused_by_name(loop, data):
    ctrl, quant, bus, out, state = loop
    node = data.draw(st.sampled_from([ctrl, quant]))
    name = data.draw(st.sampled_from(_spec_names(node)))
    value = data.draw(param_values())
    try:
        p = Parameter(name, value=value)
    except (TypeError, ValueError):
        return  # not a ROS parameter value at all (e.g. a mixed list): ros2 param set cannot send it
    before = node.get_parameter(name).value
    res = node.set_parameters([p])[0]
    if not res.successful:
        # rclpy checks the type before any callback and says only "Wrong parameter type, expected ... got
        # ..." (the request names the parameter; heli param set prints it); every other refusal names it
        assert name in res.reason or res.reason.startswith("Wrong parameter type, expected"), (name, value,
                                                                                              res.reason)
        assert node.get_parameter(name).value == before
    # the ages that skip a late message in real time are off for the check: the genuine stream here comes at
    # the test's pace, not the plant's (an earlier example's max_measurement_age on a slow machine left every
    # measurement "late" and unanswered, by design)
    ctrl.set_parameters([Parameter("max_measurement_age", value=0.0)])
    quant.set_parameters([Parameter("max_command_age", value=0.0)])
    out["cmd"].clear()
    stamps = _genuine(ctrl, bus, state, 5)
    answered = {COMMAND.read(Float64MultiArray(data=row))[1] for row in out["cmd"]}
    assert stamps[-1] in answered and _all_finite(out["cmd"]), (name, value)


def test_the_sim_and_the_driver_take_any_command_without_harm():
    """The plants' command callbacks: generated arrays never raise and never reach the state."""
    from heli_driver.driver_node import DriverNode
    from heli_sim.sim_node import SimNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    sim = SimNode(context=ctx)
    drv = DriverNode(context=ctx, parameter_overrides=[Parameter("board", value="emulated")])
    try:
        @settings(max_examples=200, deadline=None)
        @given(arrays())
        def feed(m):
            sim._on_command(m)
            drv._on_command(m)
            assert all(map(math.isfinite, sim.x.tolist())) and all(map(math.isfinite, sim.h))
            h, ns, _t = drv.loop._cmd
            assert all(map(math.isfinite, h)) and all(abs(v) <= 24.0 for v in h)

        feed()
    finally:
        drv.on_exit()
        sim.destroy_node()
        drv.destroy_node()
        rclpy.try_shutdown(context=ctx)


def test_a_jump_without_the_time_to_match_restarts_the_controller_after_three_measurements():
    """The stamps jump ahead by 5 s within milliseconds of wall time (a plant restarted elsewhere, a
    replay): the first two are not believed on their own, the third confirms the stream, the controller
    restarts (fresh estimates, reference from t = 0) and answers it; a single far stamp in between
    genuine ones never does."""
    from heli_control.controller_node import ControllerNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    bus = IntraProcessBus()
    ctrl = ControllerNode(bus=bus, context=ctx)
    answered, refs = [], []
    bus.subscribe(TOPICS["voltage_command"], lambda m: answered.append(COMMAND.read(m)[1]))
    bus.subscribe(TOPICS["reference"], lambda m: refs.append(list(m.position)))
    msg = make_joint_state()

    def send(ns):
        ctrl._on_joint_state(fill_joint_state(msg, ns, (0.01, 0.0), (0.0, 0.0)))
        bus.drain()

    try:
        for k in range(200):
            send(k * T)
        send(10**12)  # one stray far ahead
        send(200 * T)
        assert ctrl.restarts == 0 and answered[-1] == 200 * T and 10**12 not in answered
        re_arm = 5 * 10**9
        for k in range(3):
            send(re_arm + k * T)
        assert ctrl.restarts == 1 and answered[-1] == re_arm + 2 * T and re_arm not in answered
        assert refs[-1] == [0.01, 0.0]  # the reference from t = 0, from rest where the body is (Rejoin)
        assert ctrl.ctrl.kappa == 1.0  # fresh estimates (kappa_0)
        send(re_arm + 3 * T)
        assert answered[-1] == re_arm + 3 * T and ctrl.restarts == 1
    finally:
        ctrl.destroy_node()
        rclpy.try_shutdown(context=ctx)
