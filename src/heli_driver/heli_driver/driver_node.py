"""heli_driver: the Quanser Aero 2 (or its emulation) as the graph's plant — a drop-in for heli_sim.

Same topics, types and units as heli_sim: it publishes /heli/joint_states (encoder
angles, tachometer rates) and applies /heli/voltage_quantized.  Thin: the board, its
safety layer and the loop's timing are :class:`heli_driver.loop.BoardLoop` (no ROS);
this node wires it to the topics, the parameters (limits, ``armed``), the services
(``~/arm``, ``~/reset``, ``~/zero_encoders``) and /diagnostics.

Measurements are published only while armed (and once ``wait_for_subscribers`` nodes
listen and a quantizer publishes): a disarmed or tripped helicopter teaches the
controller nothing.  A person's view of the rig is /heli/rig/joint_states (``RIG_STATE_TOPIC``): the
attitude at 50 Hz in every state, so the encoders can be checked by hand while disarmed.

Exit paths: end of ``duration`` (armed time), Ctrl-C, SIGTERM, the orchestrator's stop,
a board error or a bug in the loop — each ends in ``Aero2Board.close()``: 0 V, amplifiers
off, LED red, task stopped, board closed.  If the process is killed outright, the HIL
watchdog (``hil_watchdog_timeout``) puts the outputs to 0 V and the amplifiers off.
"""

from __future__ import annotations

import time
from collections import deque

from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from heli_msgs_py.interface import (LOOP_READERS, LOOP_WRITER_QOS, NODE_NAMES, QUANTIZED, RIG_STATE_HZ, RIG_STATE_TOPIC,
                                    TOPICS, fill_joint_state, make_joint_state)
from heli_nodekit.guard import expected_spec, loop_reader_spec
from heli_nodekit.loop_node import LoopNode
from heli_nodekit.params import ParamSpec
from heli_nodekit.runner import StartupError, main_for
from heli_sim.presets import why_not

from . import safety
from .board import BoardError, QuanserAero2Board
from .emulated_hil import FAULTS, EmulatedAero2Board, parse_hand_script
from .loop import BoardLoop, LoopHooks

__all__ = ["DriverNode", "driver_specs", "main"]


def driver_specs() -> list[ParamSpec]:
    d = safety.SafetyLimits()
    return [
        ParamSpec("board", "quanser", "quanser: the real Aero 2 (Quanser HIL SDK); emulated: heli_sim's model",
                  choices=("quanser", "emulated"), read_only=True),
        ParamSpec("board_identifier", "0", "HIL board identifier (\"0\" = the first Aero 2)", read_only=True),
        ParamSpec("rate_hz", 500.0, "board sampling rate = loop rate, Hz", lo=50.0, hi=2000.0, read_only=True),
        ParamSpec("hil_watchdog_timeout", 0.1, "HIL watchdog: outputs off if not reloaded within this, s",
                  lo=0.01, hi=1.0, read_only=True),
        ParamSpec("voltage_limit", d.voltage_limit, "clamp on each motor voltage, V (18 V recommended)", lo=0.1,
                  hi=safety.MAX_VOLTAGE),
        ParamSpec("command_timeout", d.command_timeout, "no fresh command for this long: the controlled stop "
                  "(brake_time), then 0 V, s", lo=0.002, hi=safety.MAX_COMMAND_TIMEOUT),
        ParamSpec("brake_time", d.brake_time, "the command watchdog's controlled stop: brake the body's motion for "
                  "this long after the last fresh command, then 0 V, s (0: 0 V at once)", lo=0.0,
                  hi=safety.MAX_BRAKE_TIME),
        ParamSpec("brake_gain", d.brake_gain, "the controlled stop's deceleration per rad/s of motion, 1/s",
                  lo=0.1, hi=100.0),
        ParamSpec("brake_deadband", d.brake_deadband, "motion the controlled stop leaves alone, rad/s", lo=0.0,
                  hi=1.0),
        ParamSpec("brake_model", d.brake_model, "the preset whose nominal B turns the braking deceleration into "
                  "volts: paper, aero2 or a preset file's path", validate=why_not),
        ParamSpec("command_loss_trip", d.command_loss_trip, "trip (latched) when commands that were flowing since "
                  "arming stop for this long, s (0: never, the watchdog's 0 V holds until they resume; a graph split "
                  "across hosts, run --only, sets 0.2)", lo=0.0, hi=safety.MAX_COMMAND_LOSS),
        ParamSpec("pitch_limit", d.pitch_limit, "trip when |pitch| exceeds this, rad", lo=0.01, hi=1.2),
        ParamSpec("yaw_limit", d.yaw_limit, "trip when |yaw| exceeds this, rad", lo=0.01, hi=3.2),
        ParamSpec("current_limit", d.current_limit, "trip when a motor current exceeds this, A", lo=0.05, hi=2.0),
        ParamSpec("stuck_volts", d.stuck_volts, "encoder check: trip if frozen under more than this, V", lo=0.5,
                  hi=safety.MAX_VOLTAGE),
        ParamSpec("stuck_time", d.stuck_time, "encoder check: for this long, s", lo=0.05, hi=10.0),
        ParamSpec("command_wait", 0.0015, "wait for the command answering a measurement until this long after "
                  "its sample, s (keep below the period: the rest of the loop needs ~0.3 ms)", lo=0.0, hi=0.01),
        ParamSpec("velocity_source", "tachometer", "tachometer (board channels 14002/14003) or difference "
                  "(encoder differences, 10 ms low-pass)", choices=("tachometer", "difference"), read_only=True),
        ParamSpec("duration", 0.0, "stop after this much armed time, s (0: never)", lo=0.0, hi=1e6, read_only=True),
        ParamSpec("wait_for_reset", False, "with a duration: a trip does not end the run (it waits for reset and "
                  "re-arming); without one a trip never ends it", read_only=True),
        ParamSpec("lock_memory", False, "lock the driver's memory (mlockall): no page fault in the loop",
                  read_only=True),
        ParamSpec("cpu_affinity", (-1,), "CPUs the board loop thread may run on (-1: any)", lo=-1, hi=1023,
                  read_only=True),
        ParamSpec("realtime_priority", 0, "SCHED_FIFO priority of the board loop thread (0: normal scheduling)",
                  lo=0, hi=99, read_only=True),
        ParamSpec("wait_for_subscribers", 1, "publish once this many nodes subscribe to the measurements",
                  lo=0, hi=100, read_only=True),
        ParamSpec("emulated_case", 2, "emulated board: Section IV uncertainty case", choices=(1, 2), read_only=True),
        ParamSpec("emulated_preset", "aero2", "emulated board: the plant's preset (aero2, paper or a preset file's "
                  "path: a lab's identified rig)", validate=why_not, read_only=True),
        ParamSpec("emulated_fault", "", "emulated board: injected fault", choices=FAULTS, read_only=True),
        ParamSpec("emulated_fault_after", 0.0, "emulated board: fault starts this long after the amplifiers are "
                  "first enabled (armed), s", lo=0.0,
                  hi=1e6, read_only=True),
        ParamSpec("emulated_trace", "", "emulated board: append every output change to this file (JSON lines)",
                  read_only=True),
        ParamSpec("emulated_disturbance", -1.0, "emulated board: the disturbance's amplitude, rad/s^2 (negative: "
                  "the aero2 preset's)", lo=-1.0, hi=10.0, read_only=True),
        ParamSpec("emulated_hand", "", "emulated board: a person's hand on the body, T=PITCH,YAW;T=release;... "
                  "(s from open, rad): rehearses checking the encoders by hand", read_only=True,
                  validate=_hand_script_error),
        ParamSpec("remote_nodes", "", "the graph's nodes another orchestrator runs, maybe on another host "
                  "(run --only; comma-separated): named in a command-loss trip", read_only=True),
        expected_spec("driver"),
        loop_reader_spec("best_effort"),
    ]


def _hand_script_error(text: str) -> str:
    try:
        parse_hand_script(text)
    except ValueError as e:
        return str(e)
    return ""


def _limits(v: dict) -> safety.SafetyLimits:
    return safety.SafetyLimits(voltage_limit=v["voltage_limit"], command_timeout=v["command_timeout"],
                               pitch_limit=v["pitch_limit"], yaw_limit=v["yaw_limit"],
                               current_limit=v["current_limit"], stuck_volts=v["stuck_volts"],
                               stuck_time=v["stuck_time"], command_loss_trip=v["command_loss_trip"],
                               brake_time=v["brake_time"], brake_gain=v["brake_gain"],
                               brake_deadband=v["brake_deadband"], brake_model=v["brake_model"]).validate()


def command_source(remote_nodes: str) -> str:
    """The words a command-loss trip adds about where the commands come from (``remote_nodes``: the loop's
    nodes on another host)."""
    quantizer, controller = NODE_NAMES["quantizer"], NODE_NAMES["controller"]
    remote = {n.strip() for n in remote_nodes.split(",")}
    if quantizer in remote:
        return f" from {quantizer}, which runs on the other host: the link to it is down, or that host stopped"
    if controller in remote:
        return (f" from {quantizer}, whose input {controller} runs on the other host: the link to it is down, or "
                f"that host stopped")
    return f" from {quantizer}"


class DriverNode(LoopNode):
    """The Aero 2: its board loop (heli_driver.loop) reads, checks and writes on its own thread; this node
    publishes the measurements, hands it the quantized commands, and offers arm, reset and zero-encoders."""

    def __init__(self, bus=None, **kwargs):
        if bus is not None and not bus.threaded:
            raise StartupError("heli_driver: a composed driver needs a threaded bus (its loop drains it)")
        super().__init__("driver", bus, hardware_id="aero2", **kwargs)
        p = self.live_parameters(driver_specs(), _limits).values
        self.watch_publishers(p["expected_publishers"])
        self.declare_parameter("armed", False, ParameterDescriptor(
            description="amplifiers on and commands applied (refused while a trip is latched)"))
        self.add_on_set_parameters_callback(self._on_set_armed)
        self.wait_for = p["wait_for_subscribers"]
        self._js = make_joint_state()
        self._logs: deque[tuple[str, str]] = deque()  # the loop thread's log lines (see _log)
        self.loop = None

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
            raise StartupError(f"heli_driver: cannot start the Aero 2 board: {e}"
                               + (f" (and while closing: {failed})" if failed else "")) from None
        self._rig_js = make_joint_state()
        self._pub_rig = self.create_publisher(JointState, RIG_STATE_TOPIC, LOOP_WRITER_QOS)
        hooks = LoopHooks(publish=self._publish, may_publish=self._may_publish, log=self._log,
                          disarmed=self._disarmed, take_limits=self.live.take,
                          written=bus.send_deferred if bus is not None else (lambda: None),
                          rig_state=self._publish_rig)
        self.loop = BoardLoop(board, self.live.snapshot, hooks, rate_hz=p["rate_hz"], command_wait=p["command_wait"],
                              duration=p["duration"], stall_timeout=p["hil_watchdog_timeout"],
                              velocity_source=p["velocity_source"], realtime_priority=p["realtime_priority"],
                              end_on_trip=not p["wait_for_reset"], lock_memory=p["lock_memory"],
                              cpus=tuple(c for c in p["cpu_affinity"] if c >= 0),
                              command_source=command_source(p["remote_nodes"]),
                              rig_every=round(p["rate_hz"] / RIG_STATE_HZ))
        for note in board.notes:
            self.get_logger().warning(note)
        self._pub_js = self.loop_publisher(JointState, "joint_states")
        self._sub = self.loop_subscription(Float64MultiArray, "voltage_quantized", self._on_command,
                                           LOOP_READERS[p["loop_reader"]])
        self.create_service(SetBool, "~/arm", self._srv_arm)
        self.create_service(Trigger, "~/reset", self._srv_reset)
        self.create_service(Trigger, "~/zero_encoders", self._srv_zero)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.01, self.loop.supervise, clock=wall)
        self.create_timer(0.1, self._guard, clock=wall)
        self.create_timer(0.02, self._write_logs, clock=wall)
        self.report_every(1.0, clock=wall, in_slack=False)  # the loop has its own thread
        # the loop starts with the executor, not here: the runner's start-up work (the other nodes, a full
        # garbage collection, the executor) holds the GIL for up to ~100 ms under load, and an armed loop
        # thread kept from its board that long meets the watchdogs before its first command
        self._starter = self.create_timer(0.0, self._start_loop, clock=wall)

    def _start_loop(self) -> None:
        self._starter.cancel()
        self.loop.start()
        if self.get_parameter("armed").value:
            self.loop.request(lambda: self.loop.arm(True))

    @property
    def finished(self) -> bool:
        return self.loop is not None and self.loop.finished

    @property
    def exit_code(self) -> int:
        return self.loop.exit_code if self.loop is not None else 0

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

    def _disarmed(self) -> None:
        if self.get_parameter("armed").value:
            self.set_parameters([Parameter("armed", value=False)])

    # -- commands, parameters and services (executor thread) ---------------------------------
    def _guard(self) -> None:
        """A foreign publisher on a loop topic while armed: trip (latched, naming it)."""
        if self.guard.check() and self.loop.safety.armed and not self.loop.safety.trip:
            reason = f"foreign publisher: {self.guard.describe()}"
            self.loop.request(lambda: self.loop.trip(reason))

    def _on_command(self, msg: Float64MultiArray) -> None:
        parsed = self.health.parse(TOPICS["voltage_quantized"], self._read_command, msg)
        if parsed is not None:
            self.loop.command(parsed[0], parsed[1], time.monotonic())

    @staticmethod
    def _read_command(msg):
        return QUANTIZED.read(msg, bound=safety.MAX_VOLTAGE)  # beyond the amplifiers' range: not a real command

    def _on_set_armed(self, params) -> SetParametersResult:
        result = SetParametersResult(successful=True)
        for p in params:
            if p.name != "armed":
                continue
            if p.type_ != Parameter.Type.BOOL:
                return SetParametersResult(successful=False, reason="armed must be a bool")
            if self.loop is None:  # the declaration, before the board is open: arming waits for the loop
                continue
            if p.value and self.loop.safety.trip:
                return SetParametersResult(successful=False,
                                           reason=f"tripped ({self.loop.safety.trip}): call ~/reset first")
            if p.value and self.guard.check():
                return SetParametersResult(successful=False, reason=f"foreign publisher on a loop topic: "
                                           f"{self.guard.describe()} (another graph in this domain?)")
            self.loop.request(lambda on=p.value: self.loop.arm(on))
        return result

    def _srv_arm(self, request, response):
        res = self.set_parameters([Parameter("armed", value=bool(request.data))])[0]
        response.success, response.message = res.successful, res.reason or ("armed" if request.data else "disarmed")
        return response

    def _srv_reset(self, request, response):
        refusal = self.loop.reset_refusal()
        if refusal:
            response.success, response.message = False, refusal
            return response
        self.loop.request(self.loop.reset)
        response.success, response.message = True, "trip cleared; disarmed (arm to continue)"
        return response

    def _srv_zero(self, request, response):
        if self.loop.safety.armed:
            response.success, response.message = False, "disarm before zeroing the encoders"
            return response
        self.loop.request(self.loop.board.zero_encoders)
        response.success, response.message = True, "encoders zeroed: the current attitude is pitch = yaw = 0"
        return response

    def report(self) -> None:
        """The loop's values; ERROR while a trip is latched or the loop has ended on a failure."""
        loop = self.loop
        level = DiagnosticStatus.ERROR if loop.safety.trip or loop.exit_code else None
        self.health.publish({**loop.diagnostics(), **self.guard.diagnostics(), "held_for_readers": self.match.held},
                            level=level, message=loop.safety.trip or loop.board_status)

    def on_shutdown(self) -> None:
        self.loop.stop()
        self._write_logs()
        if self.bus is not None:
            self.bus.send_deferred()  # what the last step published for observers
        self.report()


main = main_for(DriverNode)

if __name__ == "__main__":
    main()
