"""A run of the graph as named phases: preflight, observers, consumers, the other side, plant, arm,
supervise, exit code, stop.  :func:`run_graph` calls them in that order; each phase returns the run's
exit code so far (0: go on) and none changes the plan."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

from heli_msgs_py.interface import parse_expected
from heli_nodekit.exit_codes import Exit

from ..graphs import ARM_SETTLE, LIVE, RECORDER, expected_publishers, node_names
from ..procs import stops_recorded
from .children import Child
from .monitor import Monitor
from .options import Refused, RunOptions, graph_of, network_line, ros_environment
from .plan import plan
from .sides import ORCHESTRATOR, OtherSide, orchestrator_name, other_sides

__all__ = ["GraphRun", "run_graph", "check_recording"]


def run_graph(opt: RunOptions, result: dict | None = None, stops: list[int] | None = None) -> int:
    """Run the graph until the plant finishes, a node dies, or a signal; returns the exit code.

    ``result`` gets the nodes' last /diagnostics values (``status``), CPU and memory per process; ``stops``:
    the signals the caller recorded before the run began (any: nothing starts, the run ends as stopped)."""
    run = GraphRun(opt, stops)
    code = run.run()
    if result is not None:
        result.update(run.result)
    if opt.record and code == Exit.OK:
        code = check_recording(Path(opt.record))
    return int(code)


class GraphRun:
    """One run: the plan's children, the orchestrator's node, and what the phases learn on the way."""

    def __init__(self, opt: RunOptions, stops: list[int] | None = None):
        self.opt = opt
        self.plan = plan(opt)  # ValueError before anything starts
        self.children = [Child(spec) for spec in self.plan.children]
        self.plant = next((c for c in self.children if c.spec.role == "plant"), None)  # None: on the other side
        self.graph = graph_of(opt)
        self.env = ros_environment(opt)
        self.mine = parse_expected(expected_publishers(self.graph))
        self.monitor: Monitor | None = None
        self.stop_requested: list[int] = stops if stops is not None else []
        self.failed: tuple[str, int] | None = None  # (child, exit code) of the child that ended the run
        self.remote: set[str] = set()  # the nodes the other side's orchestrators start (--only)
        self.expected: list[str] = []  # the nodes waited for so far
        self.t0 = self.t_up = time.monotonic()
        self.result: dict = {}
        self._last_line = ""  # the status line printed last
        self.relay = None  # heli param's way in (heli_bringup.relay), once the graph is up

    def run(self) -> int:
        code = Exit.OK
        with stops_recorded(self.stop_requested):  # asked to stop: in order, by the phases
            try:
                if self.stop_requested:  # stopped while it planned: nothing starts
                    return self.exit_code(code)
                self.monitor = Monitor(driver=self.drives_driver, env=self.env,
                                       name=orchestrator_name(self.children, self.plan.elsewhere))
                self.preflight()
                for phase in (self.start_observers, self.start_consumers, self.wait_for_other_side, self.start_plant,
                              self.arm, self.serve_parameters, self.supervise):
                    if code != Exit.OK or self.stop_requested:
                        break
                    code = phase()
                code = self.exit_code(code)
            finally:
                self.stop_all(code)
        return code

    # -- the phases ---------------------------------------------------------------------------
    def preflight(self) -> None:
        """Refuse (:class:`Refused`) a domain another graph is using, before anything starts."""
        if self.opt.preflight <= 0:
            return
        here, elsewhere = self.plan.here, self.plan.elsewhere
        if elsewhere:  # the other side's nodes may be up already: only this side's names must be free
            names = [*here, *(n for c in self.children for n in c.nodes if n not in here), ORCHESTRATOR]
            theirs = {t: n for t, n in self.mine.items() if n in elsewhere}
        else:
            names, theirs = [*node_names(self.graph), RECORDER.name, LIVE.name], None
        found = self.monitor.preflight([*names, self.monitor.node.get_name()], self.opt.preflight, theirs)
        if found:
            raise Refused(f"{network_line(self.env).split(',')[0]} is in use: {', '.join(found)}. Another graph "
                          f"runs in this domain: pick a free one with --domain N (or ROS_DOMAIN_ID), see "
                          f"docs/networking.md")

    def start_observers(self) -> int:
        """The recorder first, so it hears every node from its first message."""
        for c in self.children:
            if c.name != RECORDER.name:
                continue
            c.start(self.env)
            while not self.monitor.discovered(c.nodes) and c.proc.poll() is None and not self.stop_requested:
                if time.monotonic() - self.t0 > self.opt.discovery_timeout:
                    break
                self.monitor.spin(0.05)
        return Exit.OK

    def start_consumers(self) -> int:
        """Every other process but the plant (it starts last, with its consumers up: less start-up load)."""
        for c in self.children:
            if c is not self.plant and c.proc is None:
                c.start(self.env)
        self.expected = [n for c in self.children if c.proc is not None for n in c.nodes]
        return self._wait_for(self.expected, self._discovery_expired)

    def wait_for_other_side(self) -> int:
        """For as long as it takes (a person starts the other side): its nodes, or, with the plant here, its
        orchestrator, whose name says whether a recorder runs there (the plant then waits for it)."""
        elsewhere = self.plan.elsewhere
        if not elsewhere:
            return Exit.OK
        print(f"heli: this side up ({', '.join(self.expected) or 'no node yet'}) in {time.monotonic() - self.t0:.1f} "
              f"s; waiting for the other side's {', '.join(elsewhere)}", flush=True)
        me = self.monitor.node.get_name()
        code = self._wait_for([*self.expected, *(n for n in elsewhere if self.plant is None)], lambda: (
            self.opt.timeout is not None and time.monotonic() - self.t0 > self.opt.timeout
            and f"the other side's nodes not discovered after {self.opt.timeout:g} s"),
            lambda: other_sides(self.monitor.node.get_node_names(), me) is not None)
        self.remote = other_sides(self.monitor.node.get_node_names(), me) or set()
        self.t_up = time.monotonic()
        return code

    def start_plant(self) -> int:
        if self.plant is None:
            return Exit.OK
        self.plant.start(self.env, self.plant.spec.argv_for(self.remote))
        self.expected = [n for c in self.children for n in c.nodes]
        return self._wait_for([*self.expected, *self.plan.elsewhere], self._discovery_expired)

    @property
    def drives_driver(self) -> bool:
        """This side runs the hardware graph's plant, the driver: it takes the driver's lifecycle through
        configure (and activate with --arm), as a lifecycle manager would."""
        return self.opt.hardware and self.plant is not None

    def arm(self) -> int:
        """Configure the driver (its board opens: the graph is up), say the graph is up, and activate it (run
        hardware --arm) once start-up load has settled."""
        if any(c.exited() is not None for c in self.children):
            return Exit.OK  # supervise reports the node that ended
        if self.drives_driver:
            if not self.monitor.wait_for_recorder(self.opt.discovery_timeout):  # the bag holds every transition
                print(f"heli: WARNING: {RECORDER.name} has not subscribed to the measurements after "
                      f"{self.opt.discovery_timeout:g} s; going on (the bag misses the start)", file=sys.stderr)
            refusal = self.monitor.drive_driver("configure", self.opt.discovery_timeout)
            if refusal:
                print(f"heli: the driver did not configure: {refusal}; stopping the graph", file=sys.stderr)
                return Exit.USAGE
        print(f"heli: graph up ({', '.join([*self.expected, *self.plan.elsewhere])}) in "
              f"{time.monotonic() - self.t0:.1f} s", flush=True)
        for c in self.children:
            c.stats.sample(c.proc.pid)
            c.stats.mark_up()
        if not (self.opt.arm and self.drives_driver):
            return Exit.OK
        self.monitor.spin(ARM_SETTLE)  # a burst of late commands is worst at the start
        refusal = self.monitor.drive_driver("arm", self.opt.discovery_timeout)
        if refusal:
            print(f"heli: arming refused: {refusal}", file=sys.stderr)
            return Exit.FAILED
        print("heli: driver armed (active)", flush=True)
        return Exit.OK

    def serve_parameters(self) -> int:
        """``heli param``'s relay: a client that has discovered the graph, so a call takes a service's time
        (heli_bringup.relay)."""
        from .monitor import start_relay

        self.relay = start_relay(self.env)
        return Exit.OK

    def supervise(self) -> int:
        """Until the plant finishes, a child ends, the other side's plant leaves, the timeout or a signal:
        the status line, and a warning for each foreign publisher on the loop."""
        other_side = OtherSide(self.monitor, self.plan.elsewhere, self.graph[0].name if self.plant is None else None)
        tty = sys.stdout.isatty()
        last_line = last_look = 0.0
        warned: set[str] = set()
        while not self.stop_requested:
            self.monitor.spin(0.1)
            if time.monotonic() - last_look > 2.0:  # another graph or a stray publisher joined the domain
                last_look = time.monotonic()
                new = [f for f in self.monitor.others((), self.mine) if f not in warned]
                if new:  # the nodes reject what does not fit and count it; the driver trips
                    warned.update(new)
                    print(("\n" if tty else "") + f"heli: WARNING: foreign publisher on the loop: {', '.join(new)} "
                          f"(another graph in this domain, or a stray ros2 topic pub?)", file=sys.stderr)
            ended = other_side.check("\n" if tty else "")
            if ended is not None:  # the plant, on the other side, has gone: this side's run is over
                return ended
            if self.opt.timeout is not None and time.monotonic() - self.t0 > self.opt.timeout:
                print(f"heli: run not finished after {self.opt.timeout:g} s of wall time", file=sys.stderr)
                return Exit.FAILED
            gone = next(((c, rc) for c in self.children if (rc := c.exited()) is not None), None)
            if gone is not None:
                c, rc = gone
                self.failed = None if c is self.plant and rc == 0 else (c.name, rc)
                return Exit.OK
            landed = self.monitor.change_landed()
            if landed:  # a live retune answered on its own line, the status line goes on with its effect
                print(("\n" if tty else "") + "heli: " + landed, flush=True)
            if time.monotonic() - last_line > (0.5 if tty else 2.0):
                last_line = time.monotonic()
                self._last_line = self.monitor.line()
                print(("\r" if tty else "") + "heli: " + self._last_line, end="" if tty else "\n", flush=True)
        return Exit.OK

    def exit_code(self, code: int) -> int:
        """The run's code: a node's own code translated (heli_nodekit.exit_codes), a signal's, or ``code``."""
        if sys.stdout.isatty():
            print()
        if self.failed is not None:
            return self._translated(*self.failed)
        if self.stop_requested:
            print(f"heli: {signal.Signals(self.stop_requested[0]).name} received, stopping the graph", file=sys.stderr)
            return Exit.INTERRUPTED if self.stop_requested[0] == signal.SIGINT else Exit.TERMINATED
        final = self.monitor.line() if code == Exit.OK and self.monitor is not None else self._last_line
        if final != self._last_line:
            print("heli: " + final, flush=True)  # the final counts, unless just printed
        return code

    def _translated(self, name: str, rc: int) -> int:
        if name == RECORDER.name and rc == Exit.BAG_IO:
            rec = self.monitor.status.get(RECORDER.name, {})
            print(f"heli: the recorder cannot write the bag ({rec.get('io_error', 'I/O error')}): it is safe up to "
                  f"{rec.get('safe_until', 'its last flush')}; stopping the graph. `heli bag recover "
                  f"{self.opt.record}` makes it a whole bag", file=sys.stderr)
            return Exit.RECORDING
        if self.opt.hardware and self.plant is not None and name == self.plant.name and rc == Exit.TRIPPED:
            # the driver node's report (composed, the process holds three nodes: its name is not the node's)
            trip = self.monitor.status.get(self.graph[0].name, {}).get("trip", "see the driver's log")
            print(f"heli: the run ends: the driver tripped ({trip}); 0 V, amplifiers off "
                  f"(--wait-for-reset keeps a tripped run waiting for heli reset)", file=sys.stderr)
            return Exit.TRIPPED_RUN
        if rc == Exit.USAGE:  # its one-line reason is above (the SDK, a value)
            print(f"heli: node {name} could not start (its error above); stopping the graph", file=sys.stderr)
            return Exit.USAGE
        print(f"heli: node {name} exited with code {rc}; stopping the graph", file=sys.stderr)
        return Exit.FAILED

    def stop_all(self, code: int) -> None:
        """Plant first (its input goes to 0 before the controller stops), the recorder last."""
        if self.relay is not None:
            self.relay.close()
            self.relay.client.__exit__()
        for c in self.children:
            rc = c.stop()
            if rc not in (0, None, -signal.SIGTERM) and self.failed is None and code == Exit.OK:
                print(f"heli: node {c.name} stopped with code {rc}", file=sys.stderr)
        if self.monitor is None:
            return
        self.monitor.spin(0.2)  # let the last messages in
        self.result = {"status": self.monitor.status,
                       "cpu": {c.name: c.stats.cpu_fraction() for c in self.children},
                       "rss_mb": {c.name: (c.stats.rss_up_mb, c.stats.rss_mb) for c in self.children},
                       "rss_timeline": {c.name: c.stats.rss_timeline for c in self.children}}
        self.monitor.close()

    # -- helpers ------------------------------------------------------------------------------
    def _discovery_expired(self) -> str:
        late = time.monotonic() - self.t_up > self.opt.discovery_timeout
        return f"graph not discovered after {self.opt.discovery_timeout:g} s" if late else ""

    def _wait_for(self, names, expired, also=lambda: True) -> int:
        """Until ``names`` are discovered and ``also()`` holds, a child ends or a stop is asked (0), or
        ``expired()`` gives a reason (1, said)."""
        while not (self.monitor.discovered(names) and also()) and not self.stop_requested:
            if any(c.proc is not None and c.proc.poll() is not None for c in self.children):
                return Exit.OK  # supervise reports the node that ended
            why = expired()
            if why:
                print(f"heli: {why} (have {sorted(self.monitor.node.get_node_names())})", file=sys.stderr)
                return Exit.FAILED
            self.monitor.spin(0.1)
        return Exit.OK


def _accounted(bag: Path, rows: dict) -> str:
    """The recorder's total against the publishers' counts: which of the bag's messages nobody counts (the
    recorder's own /diagnostics, /parameter_events)."""
    from heli_bag.storage import read_info

    counted = sum(r for _p, r in rows.values())
    rest = []
    for t in read_info(bag).topics:
        n = t["count"] - sum(r for key, (_p, r) in rows.items() if key.split(" ")[0] == t["name"])
        if n > 0:
            rest.append(f"{n} {t['name']}")
    return f"{counted} counted by their publishers" + (f", and {', '.join(rest)} that no node counts" if rest else "")


def check_recording(bag: Path) -> int:
    """After a run: did the bag get everything the nodes published?  Prints the loss, per topic."""
    from heli_bag.storage import read_counts
    from heli_nodekit.counts import missing

    if not (bag / "metadata.yaml").is_file():
        return Exit.OK  # no complete bag: said by the caller
    rows = read_counts(bag) or {}
    lost = missing(rows)
    if not lost:
        print(f"heli: recorded every published message: {_accounted(bag, rows)}", flush=True)
        return Exit.OK
    print(f"heli: the bag lacks {sum(lost.values())} published messages: "
          + ", ".join(f"{t} {n} of {rows[t][0]}" for t, n in lost.items()), file=sys.stderr)
    return Exit.LOST
