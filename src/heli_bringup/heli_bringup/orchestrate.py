"""The graph orchestrator (`ros2 launch` is not available): start, watch and stop the nodes.

Each node of the graph (``graphs.py``) runs as its own process (or all in one with
--composed), with its YAML from the config directory (``paths.config_dir``) and the
command line's overrides, checked first (``overrides.py``).  Before anything starts the
orchestrator looks at the domain and refuses one another graph is using.  It waits until
the graph is discovered, shows a status line from /diagnostics, warns of foreign
publishers on the loop, and stops the nodes in order — plant first, so its input goes to
0 before the controller disappears — on the end of the run, Ctrl-C or SIGTERM.  If a node
dies it stops the others and exits non-zero, naming the node and its code.  It never
leaves a process behind (children also get PR_SET_PDEATHSIG).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from heli_driver.loop import EXIT_TRIPPED
from heli_nodekit import dds
from heli_msgs_py.interface import NODE_NAMES, parse_expected
from heli_bag.recorder_node import EXIT_IO, READER_NODE
from heli_nodekit.runner import EXIT_STARTUP

from .graphs import ARM_SETTLE, COMPOSED_MODULES, GRAPHS, LIVE, RECORDER, expected_publishers, node_names
from .paths import config_dir
from .procs import die_with_parent, stop_process


def _die_with_parent() -> None:
    """Child pre-exec: get SIGTERM if the orchestrator dies, whatever the cause."""
    die_with_parent()
    os.setpgrp()  # Ctrl-C in the terminal reaches only the orchestrator, which stops the nodes in order


@dataclass
class Child:
    name: str
    argv: list[str]
    proc: subprocess.Popen | None = None
    reader: threading.Thread | None = None
    nodes: tuple[str, ...] = ()
    temp_files: list[Path] = field(default_factory=list)  # removed when the child has stopped
    started_at: float = 0.0
    cpu_s: float = 0.0  # CPU time (user + system) at the last sample, s
    wall_s: float = 0.0  # wall time since start at that sample, s
    cpu_up: tuple[float, float] = (0.0, 0.0)  # (cpu_s, wall_s) when the graph was up
    rss_mb: float = float("nan")  # resident memory at the last sample, MiB
    rss_up_mb: float = float("nan")  # ... when the graph was up
    rss_timeline: list[tuple[float, float]] = field(default_factory=list)  # (wall s since start, MiB), every 10 s
    grace: float = 5.0  # s between SIGTERM and SIGKILL

    def cpu_fraction(self) -> float:
        """CPU used since the graph was up, as a fraction of one core."""
        wall = self.wall_s - self.cpu_up[1]
        return (self.cpu_s - self.cpu_up[0]) / wall if wall > 0 else float("nan")

    def sample_cpu(self) -> None:
        """Read this child's CPU time and resident memory from /proc (kept when the process is gone)."""
        try:
            fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
            pages = int(Path(f"/proc/{self.proc.pid}/statm").read_text().split()[1])
        except (OSError, IndexError, ValueError):
            return
        if pages == 0:
            return  # exited, not yet reaped (a zombie has no memory): keep the last figures of its life
        ticks = os.sysconf("SC_CLK_TCK")
        self.cpu_s = (int(fields[11]) + int(fields[12])) / ticks  # utime, stime
        self.wall_s = time.monotonic() - self.started_at
        self.rss_mb = pages * os.sysconf("SC_PAGE_SIZE") / 2**20
        if not self.rss_timeline or self.wall_s - self.rss_timeline[-1][0] >= 10.0:
            self.rss_timeline.append((self.wall_s, self.rss_mb))

    def start(self, env) -> None:
        self.started_at = time.monotonic()
        self.proc = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                                     preexec_fn=_die_with_parent, text=True, bufsize=1)
        self.reader = threading.Thread(target=self._pump, daemon=True)
        self.reader.start()

    def _pump(self) -> None:
        for line in self.proc.stdout:
            sys.stdout.write(f"[{self.name}] {line}" if line.endswith("\n") else f"[{self.name}] {line}\n")
            sys.stdout.flush()

    def stop(self) -> int | None:
        """SIGTERM, then SIGKILL; returns the exit code.  A running node takes SIGTERM as Ctrl-C (it stops
        cleanly: heli_nodekit.runner); one still importing dies of it quietly, without a traceback."""
        if self.proc is None:
            return None
        code = stop_process(self.proc, signal.SIGTERM, self.grace)
        if self.reader is not None:
            self.reader.join(timeout=2.0)
        for f in self.temp_files:
            f.unlink(missing_ok=True)
        return code


@dataclass
class RunOptions:
    case: int = 2
    controller: str = "irlc"
    duration: float = 30.0
    lockstep: bool = True
    composed: bool = False
    params: list[str] = field(default_factory=list)
    sets: list[str] = field(default_factory=list)  # node.param=value
    wait_for_subscribers: int = 1
    discovery_timeout: float = 30.0
    record: str | None = None  # bag directory (heli_recorder runs as its own process)
    hardware: bool = False  # the driver instead of the sim (real time only, the driver in its own process)
    emulated: bool = False  # hardware graph on the emulated board
    arm: bool = False  # hardware graph: arm the driver at start
    wait_for_reset: bool = False  # hardware graph with a duration: a trip does not end the run
    rt: bool = False  # hardware graph: the board loop at SCHED_FIFO 50 with its memory locked
    timeout: float | None = None  # wall seconds before the run is aborted as failed
    domain: int | None = None  # ROS_DOMAIN_ID for every process (None: the environment's)
    preflight: float = 2.0  # s to look for another graph in the domain before starting anything (0: none)
    live: int | None = None  # port of the live view (heli_foxglove), None: none
    live_host: str = "127.0.0.1"  # its bind address
    only: tuple[str, ...] = ()  # the graph's nodes this run starts (--only; empty: all); the others run elsewhere
    discovery: str | None = None  # subnet | localhost: ROS_AUTOMATIC_DISCOVERY_RANGE (None: the environment's)
    peers: tuple[str, ...] = ()  # ROS_STATIC_PEERS (hosts discovered by unicast)


#: Exit codes of run_graph beyond 0 / 1 (a node failed) / 130 / 143 (signals); 2 is the CLI's (usage).
EXIT_REFUSED = 3  # another graph in the domain: refused before anything started
EXIT_RECORDING = 4  # the recorder could not write the bag (disk full, directory removed, permission)
EXIT_LOST = 5  # the run ended, but the bag lacks messages the nodes published
EXIT_TRIPPED_RUN = 6  # the hardware run (with a duration) ended on a trip of the driver
#: ``--rt``: the board loop's SCHED_FIFO priority (ros2_control's controller_manager default).
RT_PRIORITY = 50
#: The recorder's time to drain on the way out (its drain_timeout) plus a margin, before SIGKILL, s.
RECORDER_GRACE = 20.0
#: Plant seconds a recording is assumed to last when the run has no duration (the hardware graph).
UNBOUNDED_RECORDING_S = 600.0
#: The driver's command_loss_trip when the rest of the loop runs elsewhere (--only): 100 periods without a command
#: latch a trip, so a link that comes back does not hand the helicopter back to the other host by itself.
SPLIT_COMMAND_LOSS_TRIP = 0.2
#: s without /diagnostics from a node on the other side (they come every second) before saying so.
SILENCE_WARNING = 3.0


def check_free_space(bag: Path, opt: RunOptions) -> None:
    """Refuse a recording the disk cannot hold (heli_bag.storage.bytes_needed: twice the measured rate)."""
    import shutil

    from heli_bag.storage import bytes_needed

    where = next(p for p in [bag, *bag.parents] if p.exists())
    free = shutil.disk_usage(where).free
    seconds = opt.duration if opt.duration > 0 else UNBOUNDED_RECORDING_S
    need = bytes_needed(seconds)
    if free < need:
        raise ValueError(f"--record: {where} has {free / 2**20:.1f} MiB free; {seconds:g} s of recording needs "
                         f"about {need / 2**20:.0f} MiB: free some space or record elsewhere")


class Refused(RuntimeError):
    """The run was refused before (or stopped during) its start: the domain is not ours alone."""


def ros_environment(opt: RunOptions, base: dict | None = None) -> dict:
    """The environment of every process of the run: ``--domain`` as ROS_DOMAIN_ID, ``--discovery`` as
    ROS_AUTOMATIC_DISCOVERY_RANGE, ``--peers`` as ROS_STATIC_PEERS; a whole sim graph needs no network, so
    it discovers on this machine only unless the range is set (a graph split with --only: the network's)."""
    env = dict(os.environ if base is None else base)
    if opt.domain is not None:
        env["ROS_DOMAIN_ID"] = str(opt.domain)
    if opt.discovery is not None:
        env = dds.own_settings_removed(env)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = opt.discovery.upper()
    if opt.peers:
        env["ROS_STATIC_PEERS"] = ";".join(opt.peers)
    if not opt.hardware and not opt.only and not env.get("ROS_AUTOMATIC_DISCOVERY_RANGE"):
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return env


def network_line(env: dict) -> str:
    """What the start-up line says about the network: domain, discovery range and transport."""
    peers = f", static peers {env['ROS_STATIC_PEERS']}" if env.get("ROS_STATIC_PEERS") else ""
    return f"ROS_DOMAIN_ID {env.get('ROS_DOMAIN_ID', '0')}, discovery {dds.describe(env)}{peers}"


def graph_of(opt: RunOptions):
    return GRAPHS["hardware" if opt.hardware else "sim"]


def split(opt: RunOptions) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(here, elsewhere)``: the graph's nodes this run starts and those another orchestrator runs
    (``--only``, checked: ValueError naming what is wrong)."""
    names = node_names(graph_of(opt))
    if not opt.only:
        return names, ()
    observers = {RECORDER.name: (opt.record, "--record DIR"), LIVE.name: (opt.live is not None, "--live")}
    for n in opt.only:
        if n in observers and not observers[n][0]:
            raise ValueError(f"--only {n}: it needs {observers[n][1]} (which starts it on this side)")
        if n not in names and n not in observers:
            raise ValueError(f"--only: unknown node {n!r} (this graph's: {', '.join([*names, *observers])})")
    here = tuple(n for n in names if n in opt.only)
    if opt.composed:
        raise ValueError("--only runs each node in its own process: drop --composed")
    if not here and not opt.record and opt.live is None:
        raise ValueError("--only: no node of the graph to run here")
    return here, tuple(n for n in names if n not in here)


def parse_sets(sets: list[str], graph=GRAPHS["sim"]) -> dict[str, list[tuple[str, str]]]:
    """``node.param=value`` -> ``{node: [(param, value text), ...]}``."""
    out: dict[str, list[tuple[str, str]]] = {}
    known = [*node_names(graph), RECORDER.name, LIVE.name]
    for s in sets:
        key, sep, value = s.partition("=")
        node, dot, param = key.partition(".")
        if not sep or not dot or not node or not param:
            raise ValueError(f"--set wants node.param=value, got {s!r}")
        if node not in known:
            raise ValueError(f"--set: unknown node {node!r} (known: {', '.join(known)})")
        out.setdefault(node, []).append((param, value))
    return out


def ros_value(value) -> str:
    """A value as ``-p name:=value`` text (YAML)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return ".inf" if value == math.inf else "-.inf" if value == -math.inf else repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(ros_value(v) for v in value) + "]"
    if isinstance(value, str):
        return json.dumps(value)
    return str(value)


def checked_sets(opt: RunOptions, graph, sets: dict) -> dict[str, list[str]]:
    """Every value of the run checked against the nodes' specs and the limit rule before anything starts
    (ValueError, one line); returns each node's ``-p`` items of ``--set``, as the node will read them."""
    from .overrides import check_limits, resolve

    for f in opt.params:
        if not Path(f).is_file():
            raise ValueError(f"--params: no such file {f}")
    values = resolve([*graph, RECORDER, LIVE], config_dir(), opt.params, sets)
    check_limits(values)
    return {node: [f"{name}:={ros_value(values[node][name])}" for name, _ in items] for node, items in sets.items()}


def build_children(opt: RunOptions) -> list[Child]:
    graph = graph_of(opt)
    sets = checked_sets(opt, graph, parse_sets(opt.sets, graph))
    subscribers = opt.wait_for_subscribers + (1 if opt.record else 0)
    if opt.hardware and opt.lockstep:
        raise ValueError("the hardware graph runs in real time (no --lockstep)")
    base = {
        "heli_sim": [f"case:={opt.case}", f"lockstep:={'true' if opt.lockstep else 'false'}",
                     f"duration:={float(opt.duration)!r}", f"wait_for_subscribers:={subscribers}"]
                    + (["wait_for_recorder:=true"] if opt.record and opt.lockstep and _records_measurements(opt)
                       else []),
        "heli_driver": [f"duration:={float(opt.duration)!r}", f"wait_for_subscribers:={subscribers}",
                        f"emulated_case:={opt.case}"] + (["board:=emulated"] if opt.emulated else [])
                       + (["wait_for_reset:=true"] if opt.wait_for_reset else [])
                       + ([f"realtime_priority:={RT_PRIORITY}", "lock_memory:=true"] if opt.rt else []),
        "heli_controller": [f"controller:={opt.controller}"],
        "heli_quantizer": [],
    }
    here, elsewhere = split(opt)
    if elsewhere and NODE_NAMES["driver"] in here:  # the rest of the loop is on another host
        base["heli_driver"] += [f"remote_nodes:={','.join(elsewhere)}",
                                f"command_loss_trip:={SPLIT_COMMAND_LOSS_TRIP!r}"]
    extra_files = []
    for f in opt.params:
        extra_files += ["--params-file", str(Path(f).resolve())]
    # lockstep: the plant is the time source and the recorder runs on /clock (log time = sim time); the
    # controller and quantizer are driven by the measurements' stamps and keep wall time for their 1 s
    # diagnostics -- on /clock, each would take a time-source callback every step (-25 % steps/s)
    expected = f"expected_publishers:={expected_publishers(graph)}"
    per_node = {n.name: base[n.name] + [expected] + sets.get(n.name, []) for n in graph}
    config = config_dir()
    py = sys.executable
    observers = []  # the recorder and the live view: they only subscribe
    if opt.record:
        bag = Path(opt.record).resolve()
        if bag.exists() and any(bag.iterdir()):
            raise ValueError(f"--record: {bag} exists and is not empty")
        check_free_space(bag, opt)
        argv = [py, "-m", RECORDER.module, "--ros-args", "-p", f"output:={bag}"]
        for item in (["use_sim_time:=true"] if opt.lockstep else []) + sets.get(RECORDER.name, []):
            argv += ["-p", item]
        observers = [Child(RECORDER.name, argv, nodes=(RECORDER.name,), grace=RECORDER_GRACE)]
    if opt.live is not None:  # stopped before the recorder, which records its final report
        argv = [py, "-m", LIVE.module, "--ros-args", "-p", f"port:={opt.live}", "-p", f"host:={opt.live_host}"]
        for item in sets.get(LIVE.name, []):
            argv += ["-p", item]
        observers = [Child(LIVE.name, argv, nodes=(LIVE.name,))] + observers
    if opt.composed:  # one process: node-scoped overrides go through a generated params file
        argv = [py, "-m", COMPOSED_MODULES["hardware" if opt.hardware else "sim"], "--ros-args"]
        for cfg in _config_order(graph):
            argv += ["--params-file", str(config / cfg)]
        overrides = _override_file(per_node)
        argv += extra_files + ["--params-file", str(overrides)]
        return [Child("heli_composed", argv, nodes=node_names(graph), temp_files=[overrides])] + observers
    children = []
    for n in (n for n in graph if n.name in here):
        argv = [py, "-m", n.module, "--ros-args"]
        for cfg in n.configs:
            argv += ["--params-file", str(config / cfg)]
        argv += extra_files
        for item in per_node[n.name]:
            argv += ["-p", item]
        children.append(Child(n.name, argv, nodes=(n.name,)))
    return children + observers


def _config_order(graph) -> list[str]:
    """One params-file list for all the graph's nodes that keeps each node's order (a file named again
    moves to the end: hardware.yaml after controller.yaml and quantizer.yaml, which it overrides)."""
    order: list[str] = []
    for n in graph:
        for cfg in n.configs:
            if cfg in order:
                order.remove(cfg)
            order.append(cfg)
    return order


def _records_measurements(opt: RunOptions) -> bool:
    """Does the recorder record /heli/joint_states (its progress is the last one written)?"""
    from heli_msgs_py.interface import TOPICS

    from .overrides import parse_value

    topics = ""
    for item in opt.sets:
        key, _, value = item.partition("=")
        if key == f"{RECORDER.name}.topics":
            topics = str(parse_value(value) or "")
    return not topics.strip() or TOPICS["joint_states"] in [t.strip() for t in topics.split(",")]


def _override_file(per_node: dict[str, list[str]]) -> Path:
    """A params file with each node's overrides (composed mode runs all nodes in one process)."""
    import tempfile

    import yaml

    doc = {}
    for node, items in per_node.items():
        params = {}
        for item in items:
            k, _, v = item.partition(":=")
            params[k] = yaml.safe_load(v)
        doc[node] = {"ros__parameters": params}
    fd, path = tempfile.mkstemp(prefix="heli-overrides-", suffix=".yaml")
    with os.fdopen(fd, "w") as f:
        yaml.safe_dump(doc, f)
    return Path(path)


class Monitor:
    """The orchestrator's own node: discovery and /diagnostics for the status line."""

    def __init__(self, arm_client: bool = False, env: dict | None = None, name: str = "heli_orchestrator"):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.experimental import EventsExecutor
        from rclpy.signals import SignalHandlerOptions

        from heli_msgs_py.interface import DIAGNOSTICS_QOS, TOPICS

        saved = dict(os.environ)
        # rcl reads the domain and discovery range at init, Fast DDS its transport profile when the first
        # node creates the participant: the run's environment holds until then
        os.environ.update(env or {})
        try:
            dds.init(signal_handler_options=SignalHandlerOptions.NO)
            self.node = rclpy.create_node(name)
        finally:
            os.environ.clear()
            os.environ.update(saved)
        self.rclpy = rclpy
        self.status: dict[str, dict[str, str]] = {}
        self.heard: dict[str, float] = {}  # node -> when its last /diagnostics arrived (monotonic)
        self.node.create_subscription(DiagnosticArray, TOPICS["diagnostics"], self._on_diag, DIAGNOSTICS_QOS)
        self._arm = None
        if arm_client:  # made before the executor spins: one added later from this thread was never answered
            from std_srvs.srv import SetBool

            self._arm = self.node.create_client(SetBool, "/heli_driver/arm")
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

    def arm_driver(self, timeout: float) -> str:
        """Call /heli_driver/arm (std_srvs/SetBool, true), as a user would; returns the refusal or ""."""
        from std_srvs.srv import SetBool

        end = time.monotonic() + timeout
        while not self._arm.service_is_ready():
            if time.monotonic() > end:
                return "the driver's arm service did not appear"
            time.sleep(0.02)
        # a request sent while discovery of the service's reply path is still under way can be lost (the
        # client sees the service before the service sees the client): ask again every 2 s (arming twice
        # is arming once)
        futures = [self._arm.call_async(SetBool.Request(data=True))]
        sent = time.monotonic()
        while not any(f.done() for f in futures):
            if time.monotonic() > end:
                return "no answer from the driver's arm service"
            time.sleep(0.02)
            if time.monotonic() - sent > 2.0:
                futures.append(self._arm.call_async(SetBool.Request(data=True)))
                sent = time.monotonic()
        result = next(f for f in futures if f.done()).result()
        return "" if result.success else result.message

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
        from heli_nodekit.guard import UNKNOWN
        from heli_msgs_py.interface import LOOP_PUBLISHERS, TOPICS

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
        period = (f"  period p50/p99 {sim['period_ms_p50']}/{sim['period_ms_p99']} ms"
                  if "period_ms_p99" in sim else "")
        rate = float(sim.get("steps_per_s", sim.get("loop_rate_hz", "0")))
        armed = "" if "armed" not in sim else ("armed  " if sim["armed"] == "True" else "DISARMED  ")
        trip = f"TRIPPED: {sim['trip']}  " if sim.get("trip", "-") != "-" else ""
        return (f"{trip}{armed}t = {float(sim.get('sim_time', '0')):7.2f} s  {rate:7.0f} steps/s  "
                f"|z1| = {ctl.get('abs_z1_pitch', '?')} / {ctl.get('abs_z1_yaw', '?')} rad  "
                f"stale {stale:.2f} %{period}  "
                f"rejected {sum(int(s.get('rejected_total', '0')) for s in self.status.values())}")

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.ex.remove_node(self.node)
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


#: The orchestrator's node name.  A run of part of the graph (--only) adds the names of the nodes it
#: starts (heli_orchestrator_controller_quantizer_recorder): that is how the other side learns of them.
ORCHESTRATOR = "heli_orchestrator"


def orchestrator_name(children, elsewhere) -> str:
    if not elsewhere:
        return ORCHESTRATOR
    return "_".join([ORCHESTRATOR, *(n.removeprefix("heli_") for c in children for n in c.nodes)])


def other_sides(node_names, me: str) -> set[str] | None:
    """The nodes the other side's orchestrators start, read from their names (None: none is up yet)."""
    prefix = ORCHESTRATOR + "_"
    sides = [n[len(prefix):] for n in node_names if n.startswith(prefix) and n != me]
    if not sides:
        return None
    return {"heli_" + short for side in sides for short in side.split("_")}


def plant_waits_for(opt: RunOptions, remote: set[str]) -> list[str]:
    """The plant's extra ``-p`` items when the other side runs a recorder: it counts among the
    measurements' subscribers (it subscribes last, once the loop is there), and a lockstep plant keeps
    within its window (heli_sim ``wait_for_recorder``), as with a recorder on this side."""
    if RECORDER.name not in remote:
        return []
    extra = [f"wait_for_subscribers:={opt.wait_for_subscribers + (1 if opt.record else 0) + 1}"]
    if opt.lockstep and not opt.record:
        extra.append("wait_for_recorder:=true")
    return extra


def _wait_for_nodes(monitor: Monitor, children, names, stop_requested, expired, also=lambda: True) -> int:
    """Wait until ``names`` are discovered and ``also()`` holds, a child dies or a stop is asked (0), or
    ``expired()`` gives a reason (1, said)."""
    while not (monitor.discovered(names) and also()) and not stop_requested:
        if any(c.proc.poll() is not None for c in children):
            return 0  # the caller's loop reports the dead node
        why = expired()
        if why:
            print(f"heli: {why} (have {sorted(monitor.node.get_node_names())})", file=sys.stderr)
            return 1
        monitor.spin(0.1)
    return 0


class OtherSide:
    """The graph's nodes another orchestrator runs (--only), as this side sees them: a node that leaves
    the graph, or whose /diagnostics (every second) stop for SILENCE_WARNING s, is said once; when the
    plant is over there and leaves, this side's run ends (:meth:`check`'s exit code)."""

    def __init__(self, monitor: Monitor, elsewhere, remote_plant: str | None):
        self.monitor = monitor
        self.elsewhere = tuple(elsewhere)
        self.plant = remote_plant
        self.up = set(self.elsewhere) if monitor.discovered(self.elsewhere) else set()
        self.silent: dict[str, float] = {}  # node -> when it was last heard, for the silent ones
        self._last = 0.0

    def check(self, lead: str = "") -> int | None:
        """Say what changed over there; the run's exit code once the remote plant has left, else None."""
        now = time.monotonic()
        if not self.elsewhere or now - self._last < 0.5:
            return None
        self._last = now
        present = set(self.monitor.node.get_node_names())
        self.up |= set(self.elsewhere) & present
        for n in sorted(self.up - present):
            self.up.discard(n)
            if n == self.plant:
                return self._plant_left(lead)
            print(f"{lead}heli: {n} (the other side) left the graph; this side goes on", file=sys.stderr)
        for n in self.elsewhere:
            heard = self.monitor.heard.get(n)
            if heard is None:
                continue
            if now - heard > SILENCE_WARNING and n not in self.silent:
                self.silent[n] = heard
                print(f"{lead}heli: WARNING: nothing from {n} (the other side) for {now - heard:.1f} s: the link "
                      f"or that host is down; waiting (its nodes and the driver act on their own)", file=sys.stderr)
            elif now - heard <= SILENCE_WARNING and n in self.silent:
                print(f"{lead}heli: {n} heard again after {heard - self.silent.pop(n):.1f} s", file=sys.stderr)
        return None

    def _plant_left(self, lead: str) -> int:
        from heli_nodekit.counts import FINAL_KEY

        last = self.monitor.status.get(self.plant, {})
        if last.get("trip", "-") != "-":
            print(f"{lead}heli: the run ends: {self.plant} (the other side) tripped ({last['trip']}) and stopped",
                  file=sys.stderr)
            return EXIT_TRIPPED_RUN
        if last.get(FINAL_KEY) == "true":
            print(f"{lead}heli: {self.plant} (the other side) finished; stopping this side", flush=True)
            return 0
        print(f"{lead}heli: {self.plant} (the other side) left the graph without its final report (the link, or a "
              f"crash over there); stopping this side", file=sys.stderr)
        return 1


def run_graph(opt: RunOptions, result: dict | None = None) -> int:
    """Run the graph until the plant finishes, a node dies, or a signal; returns the exit code.

    ``result["status"]`` gets the nodes' last /diagnostics values."""
    children = build_children(opt)
    stop_requested = []

    def on_signal(signum, _frame):
        stop_requested.append(signum)

    main_thread = threading.current_thread() is threading.main_thread()
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)} if main_thread else {}
    monitor = None
    code = 0
    failed: tuple[str, int] | None = None
    try:
        env = ros_environment(opt)
        graph = graph_of(opt)
        here, elsewhere = split(opt)
        monitor = Monitor(arm_client=opt.arm, env=env, name=orchestrator_name(children, elsewhere))
        mine = parse_expected(expected_publishers(graph))
        if opt.preflight > 0:
            if elsewhere:  # the other side's nodes may be up already: only this side's names must be free
                names = [*here, *(n for c in children for n in c.nodes if n not in here), ORCHESTRATOR]
                theirs = {t: n for t, n in mine.items() if n in elsewhere}
            else:
                names, theirs = [*node_names(graph), RECORDER.name, LIVE.name], None
            found = monitor.preflight([*names, monitor.node.get_name()], opt.preflight, theirs)
            if found:
                raise Refused(f"{network_line(env).split(',')[0]} is in use: {', '.join(found)}. Another graph "
                              f"runs in this domain: pick a free one with --domain N (or ROS_DOMAIN_ID), see README "
                              f"\"Running on a shared network\"")
        t0 = time.monotonic()
        recorder = [c for c in children if c.name == RECORDER.name]
        for c in recorder:  # first, so it hears every node from its first message
            c.start(env)
            while not monitor.discovered(c.nodes) and c.proc.poll() is None and not stop_requested:
                if time.monotonic() - t0 > opt.discovery_timeout:
                    break
                monitor.spin(0.05)
        plant = children[0] if graph[0].name in children[0].nodes else None  # None: on the other side
        consumers = [c for c in children if c is not plant and c.proc is None]
        for c in consumers:  # the plant last: it starts with its consumers up (less start-up load, too)
            c.start(env)
        started = [c for c in children if c.proc is not None]
        expected = [n for c in started for n in c.nodes]
        t_up = t0
        code = _wait_for_nodes(monitor, started, expected, stop_requested, lambda: (
            time.monotonic() - t_up > opt.discovery_timeout and f"graph not discovered after {opt.discovery_timeout:g} s"))
        if code == 0 and elsewhere and not stop_requested:
            # for as long as it takes (a person starts the other side): its nodes, or, with the plant here,
            # its orchestrator, whose name says whether a recorder runs there (the plant then waits for it)
            print(f"heli: this side up ({', '.join(expected) or 'no node yet'}) in {time.monotonic() - t0:.1f} s; "
                  f"waiting for the other side's {', '.join(elsewhere)}", flush=True)
            me = monitor.node.get_name()
            code = _wait_for_nodes(monitor, started, [*expected, *(n for n in elsewhere if plant is None)],
                                   stop_requested, lambda: (
                opt.timeout is not None and time.monotonic() - t0 > opt.timeout
                and f"the other side's nodes not discovered after {opt.timeout:g} s"), lambda: (
                other_sides(monitor.node.get_node_names(), me) is not None))
            if code == 0 and plant is not None and not stop_requested:
                for item in plant_waits_for(opt, other_sides(monitor.node.get_node_names(), me) or set()):
                    plant.argv += ["-p", item]
                t_up = time.monotonic()
        if plant is not None and code == 0 and not stop_requested:
            plant.start(env)
            expected = [n for c in children for n in c.nodes]
            code = _wait_for_nodes(monitor, children, [*expected, *elsewhere], stop_requested, lambda: (
                time.monotonic() - t_up > opt.discovery_timeout
                and f"graph not discovered after {opt.discovery_timeout:g} s"))
        if code == 0 and not stop_requested and not any(c.proc.poll() is not None for c in children):
            print(f"heli: graph up ({', '.join([*expected, *elsewhere])}) in {time.monotonic() - t0:.1f} s", flush=True)
            for c in children:
                c.sample_cpu()
                c.cpu_up = (c.cpu_s, c.wall_s)
                c.rss_up_mb = c.rss_mb
            if opt.arm:  # once start-up load has settled: a burst of late commands is worst at the start
                monitor.spin(ARM_SETTLE)
                if not monitor.wait_for_recorder(opt.discovery_timeout):
                    print(f"heli: WARNING: {RECORDER.name} has not subscribed to the measurements after "
                          f"{opt.discovery_timeout:g} s; arming anyway (the bag misses the start)", file=sys.stderr)
                refusal = monitor.arm_driver(opt.discovery_timeout)
                if refusal:
                    print(f"heli: arming refused: {refusal}", file=sys.stderr)
                    code = 1
                else:
                    print("heli: driver armed", flush=True)
        other_side = OtherSide(monitor, elsewhere, graph[0].name if plant is None else None)
        tty = sys.stdout.isatty()
        last_line = last_look = 0.0
        warned: set[str] = set()
        while code == 0 and not stop_requested:
            monitor.spin(0.1)
            if time.monotonic() - last_look > 2.0:  # another graph or a stray publisher joined the domain
                last_look = time.monotonic()
                new = [f for f in monitor.others((), mine) if f not in warned]
                if new:  # the nodes reject what does not fit and count it; the driver trips
                    warned.update(new)
                    print(("\n" if tty else "") + f"heli: WARNING: foreign publisher on the loop: {', '.join(new)} "
                          f"(another graph in this domain, or a stray ros2 topic pub?)", file=sys.stderr)
            ended = other_side.check("\n" if tty else "")
            if ended is not None:  # the plant, on the other side, has gone: this side's run is over
                code = ended
                break
            if opt.timeout is not None and time.monotonic() - t0 > opt.timeout:
                print(f"heli: run not finished after {opt.timeout:g} s of wall time", file=sys.stderr)
                code = 1
                break
            for c in children:
                rc = c.proc.poll()
                if rc is None:
                    c.sample_cpu()
                    continue
                if c is plant and rc == 0:
                    failed = None
                else:
                    failed = (c.name, rc)
                break
            else:
                if time.monotonic() - last_line > (0.5 if tty else 2.0):
                    last_line = time.monotonic()
                    print(("\r" if tty else "") + "heli: " + monitor.line(), end="" if tty else "\n", flush=True)
                continue
            break
        if tty:
            print()
        if failed is not None and failed == (RECORDER.name, EXIT_IO):
            rec = monitor.status.get(RECORDER.name, {})
            print(f"heli: the recorder cannot write the bag ({rec.get('io_error', 'I/O error')}): it is safe up to "
                  f"{rec.get('safe_until', 'its last flush')}; stopping the graph. `heli bag recover "
                  f"{opt.record}` makes it a whole bag", file=sys.stderr)
            code = EXIT_RECORDING
        elif failed is not None and opt.hardware and plant is not None and failed == (plant.name, EXIT_TRIPPED):
            # the driver node's report (composed, the process holds three nodes: its name is not the node's)
            trip = monitor.status.get(graph_of(opt)[0].name, {}).get("trip", "see the driver's log")
            print(f"heli: the run ends: the driver tripped ({trip}); 0 V, amplifiers off "
                  f"(--wait-for-reset keeps a tripped run waiting for heli reset)", file=sys.stderr)
            code = EXIT_TRIPPED_RUN
        elif failed is not None and failed[1] == EXIT_STARTUP:  # its one-line reason is above (the SDK, a value)
            print(f"heli: node {failed[0]} could not start (its error above); stopping the graph", file=sys.stderr)
            code = EXIT_STARTUP
        elif failed is not None:
            print(f"heli: node {failed[0]} exited with code {failed[1]}; stopping the graph", file=sys.stderr)
            code = 1
        elif stop_requested:
            print(f"heli: {signal.Signals(stop_requested[0]).name} received, stopping the graph", file=sys.stderr)
            code = 130 if stop_requested[0] == signal.SIGINT else 143
        if monitor is not None and code == 0:
            print("heli: " + monitor.line(), flush=True)
    finally:
        for c in children:  # plant first: its input goes to 0 before the controller stops; recorder last
            rc = c.stop()
            if rc not in (0, None, -signal.SIGTERM) and failed is None and code == 0:
                print(f"heli: node {c.name} stopped with code {rc}", file=sys.stderr)
        if monitor is not None:
            monitor.spin(0.2)  # let the last messages in
            if result is not None:
                result["status"] = monitor.status
                result["cpu"] = {c.name: c.cpu_fraction() for c in children}
                result["rss_mb"] = {c.name: (c.rss_up_mb, c.rss_mb) for c in children}
                result["rss_timeline"] = {c.name: c.rss_timeline for c in children}
            monitor.close()
        for s, h in old.items():
            signal.signal(s, h)
    if opt.record and code == 0:
        code = check_recording(Path(opt.record))
    return code


def check_recording(bag: Path) -> int:
    """After a run: did the bag get everything the nodes published?  Prints the loss, per topic."""
    from heli_bag.storage import read_counts
    from heli_nodekit.counts import missing

    if not (bag / "metadata.yaml").is_file():
        return 0  # no complete bag: said by the caller
    rows = read_counts(bag) or {}
    lost = missing(rows)
    if not lost:
        print(f"heli: recorded every published message ({sum(r for _p, r in rows.values())} counted)", flush=True)
        return 0
    print(f"heli: the bag lacks {sum(lost.values())} published messages: "
          + ", ".join(f"{t} {n} of {rows[t][0]}" for t, n in lost.items()), file=sys.stderr)
    return EXIT_LOST
