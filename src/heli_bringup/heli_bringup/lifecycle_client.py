"""The driver's lifecycle driven from outside, as ``ros2 lifecycle set`` drives a managed node (lifecycle_msgs
GetState / ChangeState by label): ``heli arm | disarm`` and the orchestrator's arm phase share it.

A goal is a primary state; :func:`drive` takes the transitions that lead there from where the node is
(``unconfigured`` -> configure -> ``inactive`` -> activate -> ``active``; deactivate back), asking the state after
each.  The state asked, not the ChangeState answer, says whether a step happened: a request sent again (a first
one lost while discovery completes, heli_bringup.services.call_with_resend) is refused by the state it already
reached, and the answer that arrives first may be that refusal.  A refused step's reason is in the node's log:
:class:`LogTail` reads it from /rosout, where ``ros2 lifecycle`` users see it too.
"""

from __future__ import annotations

import time

__all__ = ["GOALS", "STATE_WORDS", "drive", "drive_explained", "LogTail", "REFUSALS"]

#: heli verb -> the primary state it asks for and the states that already answer it (disarmed: unconfigured is,
#: with no board open).
GOALS = {"arm": ("active", ("active",)), "disarm": ("inactive", ("inactive", "unconfigured")),
         "configure": ("inactive", ("inactive",))}
#: A primary state in words, as heli arm | disarm say it.
STATE_WORDS = {"active": "armed (active: amplifiers on, commands applied)",
               "inactive": "disarmed (inactive: board open, 0 V, amplifiers off)",
               "unconfigured": "disarmed (unconfigured: no board open)"}
#: (from, goal) -> the transition's label.
STEPS = {("unconfigured", "inactive"): "configure", ("unconfigured", "active"): "configure",
         ("inactive", "active"): "activate", ("active", "inactive"): "deactivate"}
#: ns a log line's stamp (the node's clock, maybe another host's) may precede the request and still be its answer.
CLOCK_SLACK_NS = 1_000_000_000
#: How the driver's log begins a refused transition's reason (heli_driver.driver_node).
REFUSALS = ("activation refused: ", "configure failed: ")


def drive(call, node: str, verb: str) -> tuple[bool, str, str]:
    """Take ``node`` where ``verb`` (a key of GOALS) asks; ``call(srv_type, service, request)`` returns the
    response (it raises if the service is absent or mute).  Returns (reached, the state it is in, the step refused
    or "")."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    def state() -> str:
        return call(GetState, f"/{node}/get_state", GetState.Request()).current_state.label

    goal, done = GOALS[verb]
    now = state()
    while now not in done:
        step = STEPS.get((now, goal))
        if step is None:
            return False, now, f"no transition from {now} toward {goal}"
        call(ChangeState, f"/{node}/change_state", ChangeState.Request(transition=Transition(label=step)))
        after = state()
        if after == now:
            return False, now, f"{step} refused"
        now = after
    return True, now, ""


def drive_explained(call, node: str, verb: str, tail: "LogTail", wait) -> tuple[bool, str]:
    """:func:`drive`, and for a refused step the reason ``node`` logged (``tail``, waiting with ``wait()``):
    (reached, the state reached or the refusal in words)."""
    since = time.time_ns() - CLOCK_SLACK_NS
    ok, state, refused = drive(call, node, verb)
    if ok:
        return True, state
    why = tail.reason(node, since, wait)
    return False, f"{refused}, {state}: {why}" if why else f"{refused}, {state} (the driver's log says why)"


class LogTail:
    """/rosout as the lifecycle's users read it (reliable, transient local: the lines logged just before this
    reader matched come too); :meth:`reason` is a refused transition's line from ``node``."""

    def __init__(self, ros_node):
        from rcl_interfaces.msg import Log
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

        self.lines: list[tuple[int, str, str]] = []  # (stamp ns, node, text)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        ros_node.create_subscription(Log, "/rosout", self._on_log, qos)

    def _on_log(self, msg) -> None:
        self.lines.append((msg.stamp.sec * 1_000_000_000 + msg.stamp.nanosec, msg.name, msg.msg))

    def reason(self, node: str, since_ns: int, wait, timeout: float = 2.0) -> str:
        """The newest refusal ``node`` logged since ``since_ns`` (wall clock), waiting up to ``timeout`` s
        (``wait()`` lets the callbacks run); "" if none came."""
        end = time.monotonic() + timeout
        while True:
            found = [text for t, who, text in self.lines if who == node.lstrip("/") and t >= since_ns
                     and text.startswith(REFUSALS)]
            if found or time.monotonic() > end:
                return found[-1] if found else ""
            wait()
