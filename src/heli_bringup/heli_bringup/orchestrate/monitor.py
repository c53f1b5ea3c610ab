"""The orchestrator's own node: discovery, the nodes' /diagnostics for the status line, foreign nodes
and publishers, the driver's lifecycle (configure, arm)."""

from __future__ import annotations

import contextlib
import os
import threading
import time

from heli_msgs_py.interface import NODE_NAMES, READER_NODE
from heli_nodekit import dds

from ..graphs import RECORDER
from ..services import call_with_resend

__all__ = ["Monitor", "run_environment", "start_relay"]


@contextlib.contextmanager
def run_environment(env: dict | None):
    """This process's environment with the run's (``env``) while a node is made: rcl reads the domain and
    discovery range at init, Fast DDS its transport profile when the first node creates the participant."""
    saved = dict(os.environ)
    os.environ.update(env or {})
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def start_relay(env: dict, timeout: float = 5.0):
    """``heli param``'s relay for this run (heli_bringup.relay), or None with the reason said (the commands then
    go over DDS as before): a service client made in the run's environment, served on the run's socket."""
    import sys

    from ..relay import Relay
    from ..services import ServiceClient

    try:
        with run_environment(env):
            client = ServiceClient(timeout=timeout, name="heli_param_relay", keep_clients=True)
            domain = int(os.environ.get("ROS_DOMAIN_ID") or 0)
        return Relay(client, domain)
    except OSError as e:
        print(f"heli: no parameter relay ({e}): heli param goes over DDS", file=sys.stderr)
        return None


class Monitor:
    """The orchestrator's own node: discovery and /diagnostics for the status line."""

    def __init__(self, driver: bool = False, env: dict | None = None, name: str = "heli_orchestrator"):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor
        from rclpy.signals import SignalHandlerOptions

        from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS

        with run_environment(env):
            dds.init(signal_handler_options=SignalHandlerOptions.NO)
            self.node = rclpy.create_node(name)
        self.rclpy = rclpy
        self.status: dict[str, dict[str, str]] = {}
        self.heard: dict[str, float] = {}  # node -> when its last /diagnostics arrived (monotonic)
        self._acknowledged: tuple = ("", None)  # the last live change change_landed() said
        self.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], self._on_diag, DIAGNOSTICS_QOS)
        self._clients, self._log = {}, None
        if driver:  # made before the executor spins: one added later from this thread was never answered
            from lifecycle_msgs.srv import ChangeState, GetState

            from ..lifecycle_client import LogTail

            for srv_type, service in ((GetState, "get_state"), (ChangeState, "change_state")):
                self._clients[srv_type] = self.node.create_client(srv_type, f"/{NODE_NAMES['driver']}/{service}")
            self._log = LogTail(self.node)
        self.ex = EventsExecutor()
        self.ex.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.rclpy.ok():
            self.ex.spin_once(timeout_sec=0.05)

    def _on_diag(self, msg) -> None:
        now = time.monotonic()
        for s in msg.status:
            self.status[s.name] = {kv.key: kv.value for kv in s.values}
            self.heard[s.name] = now

    def spin(self, seconds: float) -> None:
        time.sleep(seconds)  # callbacks run on the monitor's own thread

    def drive_driver(self, verb: str, timeout: float) -> str:
        """Take the driver's lifecycle where ``verb`` asks (configure | arm: heli_bringup.lifecycle_client), as a
        user's ``ros2 lifecycle set`` would; returns the refusal with the driver's reason, or ""."""
        from ..lifecycle_client import drive_explained

        end = time.monotonic() + timeout

        def call(srv_type, name, request):
            client = self._clients[srv_type]
            while not client.service_is_ready():
                if time.monotonic() > end:
                    raise TimeoutError(f"the driver's {name} did not appear")
                time.sleep(0.02)
            result = call_with_resend(client, request, end, lambda: time.sleep(0.02))
            if result is None:
                raise TimeoutError(f"no answer from {name}")
            return result

        try:
            ok, said = drive_explained(call, NODE_NAMES["driver"], verb, self._log, lambda: time.sleep(0.05))
        except TimeoutError as e:
            return str(e)
        return "" if ok else said

    def wait_for_recorder(self, timeout: float) -> bool:
        """A recorder in the graph (on either side of a split graph) subscribes to the measurements last,
        once it has the loop's publishers and their parameters: wait for that before arming, so the bag has
        the first measurement (the driver waits for the match itself: MatchHold).  False: timed out."""
        from heli_msgs_py.interface import TOPICS

        end = time.monotonic() + timeout
        while RECORDER.name in self.node.get_node_names() and not any(
                i.node_name == READER_NODE for i in self.node.get_subscriptions_info_by_topic(TOPICS["joint_states"])):
            if time.monotonic() > end:
                return False
            time.sleep(0.05)
        return True

    def discovered(self, names) -> bool:
        have = set(self.node.get_node_names())
        return all(n in have for n in names)

    def others(self, names, expected: dict[str, str] | None = None) -> list[str]:
        """What in the domain is not this run's: nodes called ``names`` (before the start: every
        such node is another graph's), and publishers on the loop topics other than ``expected``'s
        (``{topic: node}``; None before the start: any publisher there)."""
        from heli_msgs_py.interface import LOOP_PUBLISHERS, TOPICS
        from heli_nodekit.guard import UNKNOWN

        found = []
        me = self.node.get_name()
        found += [f"node {n}" for n in sorted(set(self.node.get_node_names()) & set(names)) if n != me]
        for key in LOOP_PUBLISHERS:
            topic = TOPICS[key]
            infos = self.node.get_publishers_info_by_topic(topic)
            if expected is not None and len(infos) > 1:  # another graph's node of the same name
                found.append(f"{len(infos)} publishers on {topic} ({', '.join(sorted(i.node_name for i in infos))})")
            for info in infos:
                if info.node_name.startswith(UNKNOWN):
                    continue  # not discovered yet: the nodes' own guards settle it
                if expected is None or info.node_name != expected.get(topic) or info.node_namespace != "/":
                    found.append(f"{info.node_namespace.rstrip('/')}/{info.node_name} publishing {topic}".lstrip("/"))
        return sorted(set(found))

    def preflight(self, names, seconds: float, expected: dict[str, str] | None = None) -> list[str]:
        """Look at the domain for up to ``seconds`` (discovery of existing nodes takes 0.1-3 s here);
        ``expected``: the loop topics' publishers that may be there already (the other side of --only)."""
        end = time.monotonic() + seconds
        while True:
            found = self.others(names, expected)
            if found or time.monotonic() >= end:
                return found
            time.sleep(0.1)

    def line(self) -> str:
        sim = self.status.get("heli_sim") or self.status.get("heli_driver", {})
        ctl = self.status.get("heli_controller", {})
        if not sim:
            return "waiting for the plant's diagnostics..."
        stale = float(sim.get("stale_fraction", "0")) * 100
        period = (f"  period p50/p99 {float(sim['period_ms_p50']):.2f}/{float(sim['period_ms_p99']):.2f} ms"
                  if "period_ms_p99" in sim else "")
        rate = float(sim.get("steps_per_s", sim.get("loop_rate_hz", "0")))
        armed = "" if "armed" not in sim else ("armed  " if sim["armed"] == "True" else "DISARMED  ")
        if "lifecycle_state" in sim:  # the driver: its lifecycle's state too
            armed = f"{armed.rstrip()} ({sim['lifecycle_state']})  "
        trip = f"TRIPPED: {sim['trip']}  " if sim.get("trip", "-") != "-" else ""
        since = (f"  since {ctl['last_change']}: {ctl['rms_z1_since_change']} rad" if "last_change" in ctl else "")
        return (f"{trip}{armed}t = {float(sim.get('sim_time', '0')):7.2f} s  {rate:5.0f} steps/s  "
                f"rms |z1| last 1 s {ctl.get('rms_z1_pitch_1s', '?')} / {ctl.get('rms_z1_yaw_1s', '?')} rad  "
                f"stale {stale:.2f} %{period}  "
                f"rejected {sum(int(s.get('rejected_total', '0')) for s in self.status.values())}{since}")

    def change_landed(self) -> str:
        """Once per live change the controller applied: what, when, and the rms |z1| before it ("" if none
        since the last call)."""
        ctl = self.status.get("heli_controller", {})
        text = ctl.get("last_change", "")
        key = (text, ctl.get("last_change_t"))
        if not text or key == self._acknowledged:
            return ""
        self._acknowledged = key
        return (f"heli_controller applied {text} at t = {ctl['last_change_t']} s (rms |z1| over the second "
                f"before: {ctl['rms_z1_before_change']} rad)")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.ex.remove_node(self.node)
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()
