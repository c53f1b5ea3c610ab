"""The intra-process bus of the composed graph (heli_nodekit.intra), on a real rclpy node."""

from collections import Counter

import pytest
import rclpy
from std_msgs.msg import Float64MultiArray

from conftest import BASE_DOMAIN
from heli_msgs_py.interface import CONTROL_QOS
from heli_nodekit.intra import IntraProcessBus, LoopPublisher, loop_subscription


@pytest.fixture
def node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=BASE_DOMAIN)
    n = rclpy.create_node("test_intra", context=ctx)
    yield n
    n.destroy_node()
    rclpy.shutdown(context=ctx)


def test_bus_delivers_in_order_after_the_publishing_callback_and_counts(node):
    """A message published inside a callback is delivered after that callback returns, in FIFO order; the
    publisher counts every message; a drain runs at most ``limit`` callbacks."""
    bus = IntraProcessBus()
    sent = Counter()
    pub_a = LoopPublisher(node, Float64MultiArray, "/t/a", CONTROL_QOS, sent, bus)
    pub_b = LoopPublisher(node, Float64MultiArray, "/t/b", CONTROL_QOS, sent, bus)
    log = []

    def on_a(msg):
        log.append(("a", msg.data[0]))
        if msg.data[0] < 3:
            nxt = Float64MultiArray(data=[msg.data[0] + 1.0])
            pub_b.publish(nxt)
            log.append(("a done", msg.data[0]))

    def on_b(msg):
        log.append(("b", msg.data[0]))
        pub_a.publish(msg)

    sub = loop_subscription(node, Float64MultiArray, "/t/a", on_a, CONTROL_QOS, bus)
    loop_subscription(node, Float64MultiArray, "/t/b", on_b, CONTROL_QOS, bus)
    assert sub.get_publisher_count() == 1 and pub_a.get_subscription_count() == 1
    pub_a.publish(Float64MultiArray(data=[0.0]))
    assert log == [] and bus.pending()  # nothing runs inside publish()
    bus.drain(limit=2)
    assert log == [("a", 0.0), ("a done", 0.0), ("b", 1.0)]
    bus.drain()
    assert log[3:] == [("a", 1.0), ("a done", 1.0), ("b", 2.0), ("a", 2.0), ("a done", 2.0), ("b", 3.0), ("a", 3.0)]
    assert not bus.pending()
    assert sent == {"/t/a": 4, "/t/b": 3}


def test_without_bus_messages_go_over_dds(node):
    """Separate processes: a plain rclpy subscription gets what the LoopPublisher publishes once matched."""
    import time

    from rclpy.executors import SingleThreadedExecutor

    sent, got = Counter(), []
    pub = LoopPublisher(node, Float64MultiArray, "/t/c", CONTROL_QOS, sent)
    loop_subscription(node, Float64MultiArray, "/t/c", lambda m: got.append(list(m.data)), CONTROL_QOS)
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    end = time.monotonic() + 10.0
    while pub.get_subscription_count() < 1 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    for k in range(3):
        pub.publish(Float64MultiArray(data=[float(k)]))
    while len(got) < 3 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    assert got == [[0.0], [1.0], [2.0]] and sent["/t/c"] == 3
    ex.shutdown()


def test_threaded_bus_sends_the_observers_copies_after_the_step(node):
    """Composed hardware: in-process subscribers get the message at once, an observer outside (here a
    plain rclpy subscription) only after the loop's write calls send_deferred — then all of them, in order."""
    import time

    from rclpy.executors import SingleThreadedExecutor

    bus = IntraProcessBus(threaded=True)
    sent, inside, outside = Counter(), [], []
    pub = LoopPublisher(node, Float64MultiArray, "/t/d", CONTROL_QOS, sent, bus)
    loop_subscription(node, Float64MultiArray, "/t/d", lambda m: inside.append(m.data[0]), CONTROL_QOS, bus)
    node.create_subscription(Float64MultiArray, "/t/d", lambda m: outside.append(m.data[0]), CONTROL_QOS)
    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    end = time.monotonic() + 10.0
    while pub.get_subscription_count() < 2 and time.monotonic() < end:  # the bus's and the observer
        ex.spin_once(timeout_sec=0.05)
    for k in range(3):
        pub.publish(Float64MultiArray(data=[float(k)]))
    bus.drain()
    ex.spin_once(timeout_sec=0.3)
    assert inside == [0.0, 1.0, 2.0] and outside == [] and sent["/t/d"] == 3
    bus.send_deferred()
    while len(outside) < 3 and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    assert outside == [0.0, 1.0, 2.0]
    ex.shutdown()


def test_the_first_answers_wait_until_every_known_reader_matched_the_writers():
    """A reader the graph announces but a writer has not matched yet misses what that writer publishes:
    next to a CPU hog a composed lockstep recording lost its first 269 commands.  The controller and the
    quantizer hold their first answer until their writers have matched every reader the graph knows
    (MatchHold); the plant's resend of x(0) asks again.  Here the readers never match (transient-local
    against volatile writers), so each node holds for its wait, then answers."""
    import time

    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from heli_control.controller_node import ControllerNode
    from heli_control.quantizer_node import QuantizerNode
    from heli_msgs_py.interface import QUANTIZED, TOPICS, fill_joint_state, make_joint_state

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=BASE_DOMAIN)
    bus = IntraProcessBus()
    ctrl = ControllerNode(bus=bus, context=ctx)
    quant = QuantizerNode(bus=bus, context=ctx)
    probe = rclpy.create_node("late_readers", context=ctx)
    late = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    topics = (TOPICS["voltage_command"], TOPICS["voltage_quantized"])
    for topic in topics:
        probe.create_subscription(Float64MultiArray, topic, lambda m: None, late)
    answered = []
    bus.subscribe(TOPICS["voltage_quantized"], lambda m: answered.append(QUANTIZED.read(m)[1]))
    msg = make_joint_state()

    def measurement_zero():  # what the plant sends, and resends, until answered
        ctrl._on_joint_state(fill_joint_state(msg, 0, (0.01, 0.0), (0.0, 0.0)))
        bus.drain()

    try:
        deadline = time.monotonic() + 10.0
        while not all(ctrl.count_subscribers(t) for t in topics) and time.monotonic() < deadline:
            time.sleep(0.01)
        ctrl.match._wait = quant.match._wait = 0.5
        measurement_zero()
        assert answered == [] and ctrl.steps == 0 and ctrl.match.held == 1
        time.sleep(0.6)
        measurement_zero()  # the controller's wait is over: it answers, the quantizer holds
        assert answered == [] and ctrl.steps == 1 and quant.match.held == 1
        time.sleep(0.6)
        measurement_zero()  # a repeat: the same command again, which the quantizer now answers
        assert answered == [0] and ctrl.duplicates == 1 and ctrl.steps == 1
    finally:
        for n in (probe, ctrl, quant):
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)
