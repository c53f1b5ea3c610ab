"""The DDS ring: a message through 2-3 processes and back, timed (``python -m heli_bringup.bench.echo ...``
is another process of the ring)."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time

import numpy as np

from heli_nodekit import dds

from ..procs import stop_process

_PING, _PONG = "/heli_bench/ping", "/heli_bench/pong"


def _hop_topic(i: int) -> str:
    """The topic into process ``i`` of the ring (0: the measuring one)."""
    return _PONG if i == 0 else (_PING if i == 1 else f"/heli_bench/hop{i}")


def _spin_until(ex, cond, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)


def _message(kind: str):
    """What one hop carries: ``joint_state`` as the plant's measurement, ``array`` a 4-element
    Float64MultiArray (a command's size)."""
    from std_msgs.msg import Float64MultiArray

    from heli_msgs_py.interface import fill_joint_state, make_joint_state

    if kind == "joint_state":
        return fill_joint_state(make_joint_state(), 1, (0.1, 0.2), (0.3, 0.4))
    return Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0])


def echo_hop(seconds: float, topic_in: str, topic_out: str, kind_in: str, kind_out: str, loop_writer: bool) -> None:
    """A child process of :func:`round_trip`: answer every message on ``topic_in`` with one on
    ``topic_out``, nothing computed."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from heli_msgs_py.interface import CONTROL_QOS, LOOP_WRITER_QOS

    dds.init()
    node = rclpy.create_node(f"heli_bench_echo_{topic_in.rsplit('/', 1)[-1]}")
    answer = _message(kind_out)
    pub = node.create_publisher(type(answer), topic_out, LOOP_WRITER_QOS if loop_writer else CONTROL_QOS)
    node.create_subscription(type(_message(kind_in)), topic_in, lambda _m: pub.publish(answer), CONTROL_QOS)
    ex = EventsExecutor()
    ex.add_node(node)
    try:
        _spin_until(ex, lambda: False, seconds)
    except ExternalShutdownException:  # SIGTERM from round_trip
        pass
    rclpy.try_shutdown()


def round_trip(seconds: float, hops: int = 2, kinds: tuple[str, ...] | None = None, loop_writers: bool = False
                ) -> dict:
    """The floor under the separate-process graph: rclpy messages around a ring of ``hops`` processes
    (this one and ``hops - 1`` children; hop ``i`` carries ``kinds[i]``), the loop's executor and reader
    QoS (writers too with ``loop_writers``: keep-all), nothing computed.  Two hops: the ping-pong, from
    which three one-way hops per lockstep step (plant -> controller -> quantizer -> plant) would give
    1 / (1.5 RTT); three hops with the loop's message types and writers: that ring itself, measured — on
    two cores its three processes also wait for a core, which the ping-pong's two never do."""
    import rclpy
    from rclpy.experimental import EventsExecutor

    from heli_msgs_py.interface import CONTROL_QOS, LOOP_WRITER_QOS

    kinds = kinds or ("array",) * hops
    children = [subprocess.Popen([sys.executable, "-m", "heli_bringup.bench.echo", "echo", str(seconds + 30.0),
                                  _hop_topic(i), _hop_topic((i + 1) % hops), kinds[i - 1], kinds[i],
                                  str(int(loop_writers))])
                for i in range(1, hops)]
    dds.init()
    try:
        node = rclpy.create_node("heli_bench_ping")
        msg = _message(kinds[0])
        pub = node.create_publisher(type(msg), _PING, LOOP_WRITER_QOS if loop_writers else CONTROL_QOS)
        rtt: list[float] = []
        sent = [0.0]

        def back(_m):
            now = time.perf_counter()
            rtt.append(now - sent[0])
            sent[0] = now
            pub.publish(msg)

        node.create_subscription(type(_message(kinds[-1])), _PONG, back, CONTROL_QOS)
        ex = EventsExecutor()
        ex.add_node(node)
        _spin_until(ex, lambda: all(node.count_publishers(_hop_topic(i)) > 0 for i in range(hops))
                    and pub.get_subscription_count() > 0, 30.0)
        _spin_until(ex, lambda: False, 1.0)  # let discovery settle
        sent[0] = time.perf_counter()
        pub.publish(msg)
        _spin_until(ex, lambda: False, seconds)
    finally:
        rclpy.try_shutdown()
        for child in children:
            stop_process(child, signal.SIGTERM, 10.0)
    us = np.array(rtt) * 1e6
    p50 = float(np.percentile(us, 50)) if len(us) else math.nan
    p99 = float(np.percentile(us, 99)) if len(us) else math.nan
    out = {"round_trips": len(us), "rtt_us_p50": p50, "rtt_us_p99": p99}
    if hops == 2:
        out["lockstep_ceiling_steps_per_s"] = 1e6 / (1.5 * p50)
    else:
        out["steps_per_s"] = 1e6 / p50
    return out
