"""Message helpers (heli_msgs_py.interface) and the health helpers (heli_nodekit.health) on real messages."""

import gc
import math
import time

import pytest
import rclpy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from conftest import BASE_DOMAIN
from heli_msgs_py.interface import COMMAND, InvalidMessage, fill_joint_state, make_joint_state, read_joint_state
from heli_nodekit.health import Health, Window


def test_read_joint_state_any_order_and_exact_finite_checks():
    msg = fill_joint_state(make_joint_state(), 3_000_000_001, (0.1, 0.2), (0.3, 0.4))
    assert read_joint_state(msg) == (3_000_000_001, (0.1, 0.2), (0.3, 0.4))
    swapped = JointState(name=["yaw", "pitch"], position=[0.2, 0.1], velocity=[0.4, 0.3])
    swapped.header.stamp = msg.header.stamp
    assert read_joint_state(swapped) == read_joint_state(msg)
    huge = JointState(name=["pitch", "yaw"], position=[1e308, 1e308], velocity=[1e308, 1e308])
    assert read_joint_state(huge)[1] == (1e308, 1e308)  # finite, though their sum is not
    for bad, reason in ((JointState(name=["pitch", "pitch"], position=[0.0, 0.0], velocity=[0.0, 0.0]),
                         "unknown_joints"),
                        (JointState(name=["pitch", "yaw"], position=[0.0, 0.0], velocity=[math.inf, 0.0]),
                         "non_finite")):
        with pytest.raises(InvalidMessage) as e:
            read_joint_state(bad)
        assert e.value.reason == reason


def test_array_layout_round_trip_and_exact_finite_check():
    msg = COMMAND.fill(COMMAND.make(), [1.5, -2.0], 7_000_000_123)
    assert COMMAND.read(msg) == ((1.5, -2.0), 7_000_000_123)
    assert COMMAND.read(COMMAND.fill(COMMAND.make(), [1e308, 1e308], 1))[0] == (1e308, 1e308)
    bad = Float64MultiArray(data=[math.nan, 0.0, 0.0, 1.0])
    with pytest.raises(InvalidMessage, match="non_finite"):
        COMMAND.read(bad)


def test_window_keeps_the_last_samples():
    w = Window(size=4)
    assert len(w) == 0 and w.summary_ms("x") == {}
    for v in (0.010, 0.001, 0.002, 0.003, 0.004):  # the first one falls out
        w.add(v)
    assert len(w) == 4 and w.mean() == pytest.approx(0.0025)
    s = w.summary_ms("x", with_max=True)
    assert s["x_ms_max"] == pytest.approx(4.0) and s["x_ms_p50"] == pytest.approx(2.5)


def test_periodic_housekeeping_waits_for_the_answer_and_owns_gc():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=BASE_DOMAIN)
    node = rclpy.create_node("test_health", context=ctx)
    reports = []
    try:
        h = Health(node)
        h.periodic(3600.0, lambda: reports.append(1))
        assert not gc.isenabled()  # the node collects in its slack instead
        h._due()  # no loop traffic yet: report at once
        assert reports == [1]
        h.answered()  # loop traffic: a due report waits for the next answer
        h._due()
        assert reports == [1]
        h.answered()
        assert reports == [1, 1] and h.gc_ms >= 0.0
    finally:
        gc.enable()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def test_a_param_spec_coerces_a_yaml_or_json_value_to_its_declared_type():
    """One home for "a YAML/JSON number -> the declared type" (--set, params files, sweep axes)."""
    from heli_nodekit.params import ParamError, ParamSpec

    gain = ParamSpec("k1", (10.0, 10.0), "gains")
    assert gain.coerce([12, 3.5]) == (12.0, 3.5) and all(type(v) is float for v in gain.coerce([12, 3]))
    assert ParamSpec("rate_hz", 500.0, "").coerce(1000) == 1000.0
    assert ParamSpec("case", 2, "").coerce(1.0) == 1 and type(ParamSpec("case", 2, "").coerce(1.0)) is int
    assert ParamSpec("armed", False, "").coerce(True) is True
    for spec, value, why in ((gain, "abc", "k1 needs a list, e.g. [10.0, 10.0], got 'abc'"),
                             (gain, [1, "x"], "k1 needs a number, got 'x'"),
                             (ParamSpec("case", 2, ""), 1.5, "case needs an integer, got 1.5"),
                             (ParamSpec("case", 2, ""), True, "case needs an integer, got True"),
                             (ParamSpec("armed", False, ""), 1, "armed needs true or false, got 1"),
                             (ParamSpec("rate_hz", 500.0, ""), True, "rate_hz needs a number, got True")):
        with pytest.raises(ParamError) as e:
            spec.coerce(value)
        assert str(e.value) == why


def test_a_late_diagnostics_reader_gets_a_minute_of_reports():
    """The recorder's /diagnostics reader can match a node's writer late (a loaded fresh-clone run: the graph up
    after 27 s, 3 of a node's reports missing from the bag at keep-last 20): the writer keeps 60 for it."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor

    from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=BASE_DOMAIN)
    node = rclpy.create_node("late_diagnostics", context=ctx)
    try:
        pub = node.create_publisher(DiagnosticArray, TOPICS["diagnostics"], DIAGNOSTICS_QOS)
        for k in range(45):  # 45 s of a node's reports before anyone reads them
            pub.publish(DiagnosticArray(status=[DiagnosticStatus(name="n", message=str(k))]))
        got = []
        node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], lambda m: got.append(m.status[0].message),
                                 DIAGNOSTICS_QOS)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        end = time.monotonic() + 20
        while len(got) < 45 and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)
        assert got == [str(k) for k in range(45)], got
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
