"""heli_driver: the Quanser Aero 2 (or its emulation) as the graph's plant, a managed (lifecycle) node.

Same topics, types and units as heli_sim: it publishes /heli/joint_states (encoder angles, tachometer rates)
and applies /heli/voltage_quantized.  Thin: the board, its safety layer and the loop's timing are
:class:`heli_driver.loop.BoardLoop` (no ROS); this node wires it to the topics, the parameters (limits), the
lifecycle's standard services, ``~/reset``, ``~/zero_encoders`` and /diagnostics.

The lifecycle (``rclpy.lifecycle``: ``~/change_state``, ``~/get_state``, ``~/transition_event``, ...), as
ros2_control's hardware components have it; ``safety.py`` keeps the rules, the lifecycle is their interface:

- UNCONFIGURED: no board open.  **configure** opens it and starts the loop: 0 V, amplifiers off, the attitude on
  /heli/rig/joint_states at 50 Hz (INACTIVE: connected, safe; the loop's measurements wait for arming: a
  disarmed helicopter teaches the controller nothing);
- **activate** arms, after the checks of :meth:`DriverNode._activation_refusal` (no latched trip, no foreign
  publisher, the board sampling, the body inside its limits); a refusal is logged ("activation refused: ...",
  /rosout) and leaves it INACTIVE.  **deactivate** disarms (0 V, amplifiers off) before the loop's next step;
- a **trip** while ACTIVE disarms in the loop at once and the node follows to INACTIVE (latched, the reason in
  /diagnostics) within ``FOLLOW_PERIOD``: activate is refused until ``~/reset``;
- a **board failure** (or a hung board, or a crash of the loop) goes through error processing to UNCONFIGURED,
  the board closed, and ends the process (Exit.BOARD / LOOP_CRASH, as before: a board that failed is not
  trusted again by the same process); **cleanup** closes the board; **shutdown** from any state ends at 0 V,
  amplifiers off, board closed, and ends the process.

Exit paths (end of ``duration``, Ctrl-C, SIGTERM, the orchestrator's stop, a board error, a bug) all go
through shutdown and ``Aero2Board.close()``: 0 V, amplifiers off, LED red, task stopped, board closed.  If the
process is killed outright, the HIL watchdog (``hil_watchdog_timeout``) puts the outputs to 0 V and the
amplifiers off.
"""

from __future__ import annotations

import time
from collections import deque

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from heli_msgs_py.interface import (LOOP_READERS, LOOP_WRITER_QOS, QUANTIZED, RIG_STATE_HZ, RIG_STATE_TOPIC, TOPICS,
                                    fill_joint_state, make_joint_state)
from heli_nodekit.loop_node import LoopNode
from heli_nodekit.runner import StartupError, freeze_heap, main_for

from . import safety
from .board import BoardError, QuanserAero2Board
from .driver_params import command_source, driver_specs, limits_of
from .emulated_hil import EmulatedAero2Board
from .loop import BoardLoop, LoopHooks

__all__ = ["DriverNode", "main", "LOOP_ANSWER", "FOLLOW_PERIOD"]


OK, FAILURE, ERROR = (TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE,
                      TransitionCallbackReturn.ERROR)
#: s a transition waits for the loop (its first sample after configure; an arming or disarming request,
#: taken before the loop's next step: a board period when it runs).
LOOP_ANSWER = 1.0
#: s between two looks at whether the loop changed the state under the lifecycle (a trip, a failure).
FOLLOW_PERIOD = 0.01


class DriverNode(LifecycleNodeMixin, LoopNode):
    """The Aero 2 as a managed node: its board loop (heli_driver.loop) reads, checks and writes on its own
    thread; this node publishes the measurements, hands it the quantized commands and maps the lifecycle's
    transitions onto opening, arming, disarming and closing the board."""

    def __init__(self, bus=None, **kwargs):
        if bus is not None and not bus.threaded:
            raise StartupError("heli_driver: a composed driver needs a threaded bus (its loop drains it)")
        LoopNode.__init__(self, "driver", bus, hardware_id="aero2", **kwargs)
        LifecycleNodeMixin.__init__(self)
        _refuse_unknown_transitions(self)
        self.p = self.live_parameters(driver_specs(), limits_of).values  # the read-only ones hold for good
        self.watch_publishers(self.p["expected_publishers"])
        self.wait_for = self.p["wait_for_subscribers"]
        self._js, self._rig_js = make_joint_state(), make_joint_state()
        self._logs: deque[tuple[str, str]] = deque()  # the loop thread's log lines (see _log)
        self.loop: BoardLoop | None = None  # the last configured loop (kept after it closed: its final figures)
        self._closed_on_purpose = False  # cleanup closed it: the process stays, UNCONFIGURED
        self._finalized = False
        self._failure = ""  # why the last configure failed
        self._activate_at_start = self.p["initial_state"] == "active"
        self._pub_rig = self.create_publisher(JointState, RIG_STATE_TOPIC, LOOP_WRITER_QOS)
        self._pub_js = self.loop_publisher(JointState, "joint_states")
        self._sub = self.loop_subscription(Float64MultiArray, "voltage_quantized", self._on_command,
                                           LOOP_READERS[self.p["loop_reader"]])
        self.create_service(Trigger, "~/reset", self._srv_reset)
        self.create_service(Trigger, "~/zero_encoders", self._srv_zero)
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(FOLLOW_PERIOD, self._supervise, clock=self._wall)
        self.create_timer(0.1, self._guard, clock=self._wall)
        self.create_timer(0.02, self._write_logs, clock=self._wall)
        self.report_every(1.0, clock=self._wall, in_slack=False)  # the loop has its own thread
        if self.p["initial_state"] != "unconfigured" and self.trigger_configure() != OK:
            raise StartupError(f"heli_driver: {self._failure}")

    @property
    def finished(self) -> bool:
        """The process may end: shut down, or the loop ended by itself (its duration, a trip that ends the run, a
        failure), not closed by a cleanup."""
        return self._finalized or (self.loop is not None and self.loop.finished and not self._closed_on_purpose)

    @property
    def exit_code(self) -> int:
        return self.loop.exit_code if self.loop is not None else 0

    @property
    def lifecycle_state(self) -> str:
        """The lifecycle's current state: unconfigured, inactive, active, finalized or a transition's."""
        return self._state_machine.current_state[1]

    # -- the lifecycle's transitions (executor thread) ----------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Open the board and start its loop; 0 V, amplifiers off.  Called after start (the executor spins): the
        heap frozen again (heli_nodekit.runner.freeze_heap: the two-host link test failed 5 of 6 runs without)."""
        p = self.p
        make = EmulatedAero2Board if p["board"] == "emulated" else QuanserAero2Board
        emulation = {}
        if p["board"] == "emulated":
            emulation = {"case": p["emulated_case"], "preset": p["emulated_preset"], "fault": p["emulated_fault"],
                         "fault_after": p["emulated_fault_after"], "trace": p["emulated_trace"] or None,
                         "disturbance_amplitude": None if p["emulated_disturbance"] < 0 else p["emulated_disturbance"],
                         "hand": p["emulated_hand"]}
        board = None
        try:
            board = make(p["board_identifier"], p["rate_hz"], p["hil_watchdog_timeout"], **emulation)
            board.open()
        except BoardError as e:
            failed = board.close() if board is not None else []
            self._failure = (f"cannot start the Aero 2 board: {e}"
                             + (f" (and while closing: {failed})" if failed else ""))
            if self.executor is not None:  # at start the StartupError says it, once
                self.get_logger().error(f"configure failed: {self._failure}")
            return FAILURE
        hooks = LoopHooks(publish=self._publish, may_publish=self._may_publish, log=self._log,
                          take_limits=self.live.take,
                          written=self.bus.send_deferred if self.bus is not None else (lambda: None),
                          rig_state=self._publish_rig)
        loop = BoardLoop(board, self.live.snapshot, hooks, rate_hz=p["rate_hz"], command_wait=p["command_wait"],
                         duration=p["duration"], stall_timeout=p["hil_watchdog_timeout"],
                         velocity_source=p["velocity_source"], realtime_priority=p["realtime_priority"],
                         end_on_trip=not p["wait_for_reset"], lock_memory=p["lock_memory"],
                         cpus=tuple(c for c in p["cpu_affinity"] if c >= 0),
                         command_source=command_source(p["remote_nodes"]),
                         rig_every=round(p["rate_hz"] / RIG_STATE_HZ))
        self.loop, self._closed_on_purpose = loop, False
        for note in board.notes:
            self.get_logger().warning(note)
        if self.executor is None:  # in the constructor: the loop starts with the executor (the runner's start-up
            starter = []           # work holds the GIL until then, and freezes the heap)
            starter.append(self.create_timer(0.0, lambda: self._start_loop(loop, starter[0]), clock=self._wall))
        else:  # after start (heli run configures it so): the heap frozen as the runner does at start
            freeze_heap()
            loop.start()
        return OK

    def _start_loop(self, loop: BoardLoop, timer) -> None:
        self.destroy_timer(timer)
        loop.start()
        if self._activate_at_start and loop is self.loop:
            self._activate_at_start = False
            self.trigger_activate()  # a refusal is logged; the node stays INACTIVE

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Arm: every check first (refused: logged, INACTIVE), then the loop arms before its next step."""
        refusal = self._activation_refusal() or self.loop.set_armed(True, LOOP_ANSWER)
        if refusal:
            self.get_logger().warning(f"activation refused: {refusal}")
            return FAILURE
        return OK

    def _activation_refusal(self) -> str:
        loop = self.loop
        if loop.safety.trip:
            return f"tripped ({loop.safety.trip}): call ~/reset (heli reset) first"
        if self.guard.check():
            return f"foreign publisher on a loop topic: {self.guard.describe()} (another graph in this domain?)"
        loop.start()  # a no-op once started: an activation may come before the executor's next turn
        if loop.finished or not loop.wait_for_sample(LOOP_ANSWER):
            return f"the board gives no samples ({loop.board_status})"
        s = loop.last_sample
        beyond = safety.trip_reason(s.position, s.current, loop.limits)
        return f"the body is out of its limits now: {beyond}" if beyond else ""

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Disarm: 0 V and the amplifiers off before the loop's next step.  A loop that failed, or does not take
        the request, goes to error processing (on_error closes the board)."""
        loop = self.loop
        if loop.finished:
            return ERROR if loop.failed else OK  # it closed the board on its way out
        refusal = loop.set_armed(False, LOOP_ANSWER)
        if refusal:
            self.get_logger().error(f"deactivate: {refusal}: closing the board")
            return ERROR
        return OK

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Close the board (the process stays, UNCONFIGURED); a failed loop goes through error processing."""
        failed = self.loop.failed
        self._close(on_purpose=not failed)
        return ERROR if failed else OK

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._close(on_purpose=False)
        self._finalized = True
        return OK

    def on_error(self, state) -> TransitionCallbackReturn:
        """Error processing: the board closed (0 V, amplifiers off), UNCONFIGURED; the process ends (finished)."""
        self.get_logger().error(f"error processing: the board closed ({self.loop.board_status if self.loop else '-'})")
        self._close(on_purpose=False)
        return OK

    def _close(self, on_purpose: bool) -> None:
        if self.loop is not None:
            self.loop.stop()
        self._closed_on_purpose = on_purpose
        self._write_logs()

    def _follow(self) -> None:
        """The lifecycle follows what the loop did by itself: a trip disarmed it (ACTIVE -> INACTIVE), a failure
        ended it (error processing -> UNCONFIGURED)."""
        loop, now = self.loop, self.lifecycle_state
        if loop is None or self._closed_on_purpose:
            return
        if now == "active" and (loop.failed or loop.finished or not loop.safety.armed):
            self.trigger_deactivate()
        elif now == "inactive" and loop.failed:
            self.trigger_cleanup()

    # -- the loop's hooks (loop thread) ----------------------------------------------------
    def _publish(self, ns: int, position, velocity) -> None:
        self._pub_js.publish(fill_joint_state(self._js, ns, position, velocity))  # counts it
        if self.bus is not None:  # composed: controller and quantizer answer now, on this thread
            self.bus.drain()

    def _publish_rig(self, position, velocity) -> None:
        """The attitude for a person (RIG_STATE_TOPIC), stamped with this node's clock: not a loop message."""
        self._pub_rig.publish(fill_joint_state(self._rig_js, self.get_clock().now().nanoseconds, position, velocity))

    def _may_publish(self) -> bool:
        # the first measurement waits for every reader the graph knows to match (MatchHold)
        return (self._pub_js.get_subscription_count() >= self.wait_for and self._sub.get_publisher_count() >= 1
                and self.ready())

    def _log(self, level: str, text: str) -> None:
        """Queued, written by the executor: rclpy's logger is too slow for the loop thread (0.6 ms a line,
        27-90 ms the first; docs/design-notes.md)."""
        self._logs.append((level, text))

    def _write_logs(self) -> None:
        log = self.get_logger()  # one call site per severity: rclpy refuses to change it at one site
        while self._logs:
            level, text = self._logs.popleft()
            if level == "error":
                log.error(text)
            elif level == "warning":
                log.warning(text)
            else:
                log.info(text)

    # -- commands, timers and services (executor thread) ---------------------------------------
    def _supervise(self) -> None:
        if self.loop is not None and not self._closed_on_purpose:
            self.loop.supervise()
            self._follow()

    def _guard(self) -> None:
        """A foreign publisher on a loop topic while armed: trip (latched, naming it)."""
        loop = self.loop
        if loop is not None and self.guard.check() and loop.safety.armed and not loop.safety.trip:
            reason = f"foreign publisher: {self.guard.describe()}"
            loop.request(lambda: loop.trip(reason))

    def _on_command(self, msg: Float64MultiArray) -> None:
        parsed = self.health.parse(TOPICS["voltage_quantized"], self._read_command, msg)
        if parsed is not None and self.loop is not None:
            self.loop.command(parsed[0], parsed[1], time.monotonic())

    @staticmethod
    def _read_command(msg):
        return QUANTIZED.read(msg, bound=safety.MAX_VOLTAGE)  # beyond the amplifiers' range: not a real command

    def _open_loop(self) -> BoardLoop | None:
        """The loop, while its board is open (configured), else None."""
        loop = self.loop
        return loop if loop is not None and loop.board.is_open and not loop.finished else None

    def _srv_reset(self, request, response):
        loop = self._open_loop()
        refusal = "not configured: no board open (configure first: heli arm does)" if loop is None else \
            loop.reset_refusal()
        if refusal:
            response.success, response.message = False, refusal
            return response
        loop.request(loop.reset)
        response.success, response.message = True, "trip cleared; disarmed (activate to continue: heli arm)"
        return response

    def _srv_zero(self, request, response):
        loop = self._open_loop()
        if loop is None or loop.safety.armed:
            response.success = False
            response.message = ("disarm before zeroing the encoders" if loop is not None
                                else "not configured: no board open")
            return response
        loop.request(loop.board.zero_encoders)
        response.success, response.message = True, "encoders zeroed: the current attitude is pitch = yaw = 0"
        return response

    def report(self) -> None:
        """The loop's values and the lifecycle's state; ERROR while a trip is latched or the loop ended on a
        failure."""
        loop = self.loop
        values = loop.diagnostics() if loop is not None else {"board": "closed", "armed": False, "trip": "-"}
        values["armed"] = bool(values["armed"]) and self.lifecycle_state == "active"  # a closed loop's last is not
        level = DiagnosticStatus.ERROR if loop is not None and (loop.safety.trip or loop.exit_code) else None
        message = (loop.safety.trip or loop.board_status) if loop is not None else "unconfigured: no board open"
        self.health.publish({**values, "lifecycle_state": self.lifecycle_state, **self.guard.diagnostics(),
                             "held_for_readers": self.match.held}, level=level, message=message)

    def on_exit(self) -> None:
        """The runner's way out: the lifecycle follows the loop, then shuts down from wherever it is (0 V,
        amplifiers off, board closed); the board is closed whatever the lifecycle did."""
        try:
            self._follow()
            if self.lifecycle_state in ("unconfigured", "inactive", "active"):
                self.trigger_shutdown()
        finally:
            if self.loop is not None:
                self.loop.stop()
        self._write_logs()
        if self.bus is not None:
            self.bus.send_deferred()  # what the last step published for observers
        self.report()


def _refuse_unknown_transitions(node) -> None:
    """rclpy's ChangeState service raises (and so ends the node's executor) on a transition id the current state
    does not have -- a typo'd ``ros2 service call``; a label is checked and refused.  Refused here the same way."""
    answer = node._service_change_state.callback

    def change_state(request, response):
        try:
            return answer(request, response)
        except _rclpy.RCLError as e:
            node.get_logger().warning(f"change_state refused: transition {request.transition.id} from "
                                      f"{node.lifecycle_state}: {e}")
            response.success = False
            return response

    node._service_change_state.callback = change_state


main = main_for(DriverNode)

if __name__ == "__main__":
    main()
