"""A graph split across hosts (``--only``): how each side's orchestrator names itself, reads the other
side's nodes from the other's name, and watches the nodes over there."""

from __future__ import annotations

import sys
import time

from heli_nodekit.exit_codes import Exit

__all__ = ["ORCHESTRATOR", "orchestrator_name", "other_sides", "OtherSide", "SILENCE_WARNING"]

#: s without /diagnostics from a node on the other side (they come every second) before saying so.
SILENCE_WARNING = 3.0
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


class OtherSide:
    """The graph's nodes another orchestrator runs (--only), as this side sees them: a node that leaves
    the graph, or whose /diagnostics (every second) stop for SILENCE_WARNING s, is said once; when the
    plant is over there and leaves, this side's run ends (:meth:`check`'s exit code)."""

    def __init__(self, monitor, elsewhere, remote_plant: str | None):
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
            return Exit.TRIPPED_RUN
        if last.get(FINAL_KEY) == "true":
            print(f"{lead}heli: {self.plant} (the other side) finished; stopping this side", flush=True)
            return Exit.OK
        print(f"{lead}heli: {self.plant} (the other side) left the graph without its final report (the link, or a "
              f"crash over there); stopping this side", file=sys.stderr)
        return Exit.FAILED
