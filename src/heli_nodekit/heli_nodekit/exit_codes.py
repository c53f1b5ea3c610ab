"""Every exit code of the project, one meaning each: the ``heli`` command's and its nodes' processes'.

The orchestrator reads a node's code (10-19) and answers with the command's (0-9) — ``heli run``
documents only those; a node's own code shows in its line "node <name> exited with code <code>".
docs/graph.md's table is this module's :func:`markdown_table` (tests/test_orchestrate.py compares them).
"""

from __future__ import annotations

from enum import IntEnum

__all__ = ["Exit", "markdown_table"]


class Exit(IntEnum):
    # the heli command (heli run and every other verb)
    OK = 0
    FAILED = 1
    USAGE = 2
    DOMAIN_TAKEN = 3
    RECORDING = 4
    LOST = 5
    TRIPPED_RUN = 6
    # a node's process (what the orchestrator translates)
    DIVERGED = 10
    TRIPPED = 11
    BOARD = 12
    LOOP_CRASH = 13
    BAG_IO = 14
    # signals (128 + the signal's number, as a shell reports them)
    INTERRUPTED = 130
    TERMINATED = 143

    @property
    def meaning(self) -> str:
        return _MEANINGS[self]


_MEANINGS = {
    Exit.OK: "done",
    Exit.FAILED: "a node failed, a check or a rig-check step failed, a report refused a gapped recording, "
                 "a sweep job failed",
    Exit.USAGE: "a refused command line, parameter or file (one line says why); a node that cannot start "
                "(bad configuration, the Quanser SDK missing)",
    Exit.DOMAIN_TAKEN: "another graph runs in the ROS domain: refused before anything started",
    Exit.RECORDING: "the recorder could not write the bag (disk full, directory removed, permission)",
    Exit.LOST: "the run ended, but the bag lacks messages the nodes published (named per topic)",
    Exit.TRIPPED_RUN: "a hardware run with --duration ended on a trip of the driver",
    Exit.DIVERGED: "heli_sim: the plant's state left the finite numbers",
    Exit.TRIPPED: "heli_driver: a latched trip ended the driver (0 V, amplifiers off, board closed)",
    Exit.BOARD: "heli_driver: the board failed (open, read or write): 0 V where it still answers",
    Exit.LOOP_CRASH: "heli_driver: the board loop, or a node composed with it, raised (0 V, amplifiers off)",
    Exit.BAG_IO: "heli_recorder: the bag could not be written",
    Exit.INTERRUPTED: "Ctrl-C (SIGINT)",
    Exit.TERMINATED: "SIGTERM",
}


def markdown_table() -> str:
    """docs/graph.md's exit-code table."""
    rows = ["| code | name | meaning |", "|---|---|---|"]
    rows += [f"| {e.value} | `{e.name}` | {e.meaning} |" for e in Exit]
    return "\n".join(rows)
