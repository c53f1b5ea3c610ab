"""Replay a bag onto the graph: every recorded message republished as recorded (serialized bytes),
with its original spacing in log time divided by ``rate``, optionally looping and publishing /clock.

Like ``ros2 bag play``: messages are scheduled on their log time; each topic is
published with the QoS its publishers offered (the first recorded profile), or
the monitor QoS when none was recorded; ``--clock`` publishes the bag's time on
/clock at ``clock_hz`` (the recorded /clock, if any, is then not replayed).
The selected messages are loaded into memory before the first is sent (a 30 s
run of every topic is about 10 MB).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import yaml
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from heli_msgs_py.interface import MONITOR_QOS, TOPICS, message_class, stamp_from_ns
from heli_nodekit.stats import Window

from .storage import iter_messages, read_info

__all__ = ["PlayOptions", "Played", "WallClock", "play"]


@dataclass
class PlayOptions:
    rate: float = 1.0
    topics: list[str] = field(default_factory=list)  # empty: all
    loop: bool = False
    clock: bool = False
    clock_hz: float = 100.0
    wait_for_subscribers: float = 0.0  # wait up to this long for a subscriber on every topic, s


@dataclass
class Played:
    """What :func:`play` did: messages sent, and when each was sent after its scheduled time (s, the
    player's own clock: how far the replay fell behind the recorded spacing)."""

    sent: int = 0
    late: Window = field(default_factory=lambda: Window(100_000))  # the last 100 000 sends


class WallClock:
    """The player's clock: ``time.monotonic`` and ``time.sleep`` (a test gives it another)."""

    now = staticmethod(time.monotonic)
    sleep = staticmethod(time.sleep)


def _qos(text: str) -> QoSProfile:
    profiles = yaml.safe_load(text or "[]") or []
    if not profiles:
        return MONITOR_QOS
    p = profiles[0]
    return QoSProfile(history=HistoryPolicy.KEEP_LAST if p.get("history") != "keep_all" else HistoryPolicy.KEEP_ALL,
                      depth=max(int(p.get("depth", 10)), 1),
                      reliability=(ReliabilityPolicy.BEST_EFFORT if p.get("reliability") == "best_effort"
                                   else ReliabilityPolicy.RELIABLE),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if p.get("durability") == "transient_local"
                                  else DurabilityPolicy.VOLATILE))


def play(node, bag, opt: PlayOptions, stop: threading.Event, log=print, clock=WallClock) -> Played:
    """Publish the bag through ``node``'s publishers until done or ``stop`` is set.

    Message ``k`` of a pass is due ``(log_k - log_0) / rate`` after the pass starts on ``clock``
    and is sent as soon as it is due, never before."""
    if not opt.rate > 0.0:
        raise ValueError(f"rate must be > 0, got {opt.rate}")
    info = read_info(bag)
    wanted = [t for t in info.topics if not opt.topics or t["name"] in opt.topics]
    missing = sorted(set(opt.topics) - {t["name"] for t in info.topics})
    if missing:
        raise ValueError(f"not in the bag: {', '.join(missing)}")
    if opt.clock:
        wanted = [t for t in wanted if t["name"] != TOPICS["clock"]]
    pubs = {t["name"]: node.create_publisher(message_class(t["type"]), t["name"], _qos(t["qos"])) for t in wanted}
    clock_pub = None
    if opt.clock:
        from rosgraph_msgs.msg import Clock

        clock_pub, clock_msg = node.create_publisher(Clock, TOPICS["clock"], 10), Clock()
    end = clock.now() + opt.wait_for_subscribers
    while clock.now() < end and not stop.is_set() and any(p.get_subscription_count() < 1 for p in pubs.values()):
        clock.sleep(0.01)
    # in memory first: unpacking a chunk on the way would delay the messages due meanwhile
    messages = [(topic, log_ns, data) for topic, log_ns, _pub, data in iter_messages(bag, list(pubs))]
    done = Played()
    while not stop.is_set():
        t0_wall = clock.now()
        t0_bag = None
        next_clock = 0.0
        for topic, log_ns, data in messages:
            if t0_bag is None:
                t0_bag = log_ns
            due = t0_wall + (log_ns - t0_bag) * 1e-9 / opt.rate
            while True:  # sleep in short slices: Ctrl-C and the clock stay responsive
                now = clock.now()
                if clock_pub is not None and now >= next_clock:
                    bag_now = t0_bag + int((now - t0_wall) * opt.rate * 1e9)
                    stamp_from_ns(min(bag_now, log_ns), clock_msg.clock)
                    clock_pub.publish(clock_msg)
                    next_clock = now + 1.0 / opt.clock_hz
                if now >= due or stop.is_set():
                    break
                clock.sleep(min(due - now, 0.005))
            if stop.is_set():
                break
            pubs[topic].publish(data)
            done.sent += 1
            done.late.add(now - due)
        if not opt.loop or stop.is_set():
            break
        log(f"heli: replay: looping ({done.sent} messages so far)")
    return done
