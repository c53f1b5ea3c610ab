"""heli_driver: the Quanser Aero 2 (or its emulation) as the graph's plant — a drop-in for heli_sim.

Same topics, types and units as heli_sim: it publishes /heli/joint_states (encoder
angles, tachometer rates) and applies /heli/voltage_quantized.  The board paces the
loop, which runs on its own thread and owns the board:

    read the sample (blocks until the board's clock ticks)
    publish the measurement, wait up to ``command_wait`` for the command answering it
    safety.step(...)  ->  amplifiers, 0 V or the clamped command, LED
    write (reloads the HIL watchdog)

Measurements are published only while armed (and once ``wait_for_subscribers`` nodes
listen and a quantizer publishes): a disarmed or tripped helicopter teaches the
controller nothing.  Stamps are board time, ``k / rate_hz`` from the first published
sample, so a re-arm after a disarm shows as a gap (the controller then restarts).

Exit paths: end of ``duration`` (armed time), Ctrl-C, SIGTERM, the orchestrator's stop,
a board error or a bug in the loop — each ends in ``Aero2Board.close()``: 0 V, amplifiers
off, LED red, task stopped, board closed.  If the process is killed outright, the HIL
watchdog (``hil_watchdog_timeout``) puts the outputs to 0 V and the amplifiers off.
"""

from __future__ import annotations

import os
import threading
import time
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from heli_msgs_py.health import Health, Window
from heli_msgs_py.interface import (CONTROL_QOS, NODE_NAMES, QUANTIZED, TOPICS, fill_joint_state,
                                    make_joint_state)
from heli_msgs_py.params import LiveParams, ParamSpec
from heli_msgs_py.runner import StartupError, main_for

from . import safety
from .board import (LED, BoardError, DifferenceVelocity, EmulatedAero2Board, QuanserAero2Board, SampleClock,
                    WatchdogExpired)
from .emulated_hil import FAULTS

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
        ParamSpec("command_timeout", d.command_timeout, "0 V when no fresh command for this long, s", lo=0.002,
                  hi=safety.MAX_COMMAND_TIMEOUT),
        ParamSpec("pitch_limit", d.pitch_limit, "trip when |pitch| exceeds this, rad", lo=0.01, hi=1.2),
        ParamSpec("yaw_limit", d.yaw_limit, "trip when |yaw| exceeds this, rad", lo=0.01, hi=3.2),
        ParamSpec("current_limit", d.current_limit, "trip when a motor current exceeds this, A", lo=0.05, hi=2.0),
        ParamSpec("stuck_volts", d.stuck_volts, "encoder check: trip if frozen under more than this, V", lo=0.5,
                  hi=24.0),
        ParamSpec("stuck_time", d.stuck_time, "encoder check: for this long, s", lo=0.05, hi=10.0),
        ParamSpec("command_wait", 0.0015, "wait for the command answering a measurement until this long after "
                  "its sample, s (keep below the period: the rest of the loop needs ~0.3 ms)", lo=0.0, hi=0.01),
        ParamSpec("velocity_source", "tachometer", "tachometer (board channels 14002/14003) or difference "
                  "(encoder differences, 10 ms low-pass)", choices=("tachometer", "difference"), read_only=True),
        ParamSpec("duration", 0.0, "stop after this much armed time, s (0: never)", lo=0.0, hi=1e6, read_only=True),
        ParamSpec("realtime_priority", 0, "SCHED_FIFO priority of the board loop thread (0: normal scheduling)",
                  lo=0, hi=99, read_only=True),
        ParamSpec("wait_for_subscribers", 1, "publish once this many nodes subscribe to the measurements",
                  lo=0, hi=100, read_only=True),
        ParamSpec("emulated_case", 2, "emulated board: Section IV uncertainty case", choices=(1, 2), read_only=True),
        ParamSpec("emulated_fault", "", "emulated board: injected fault", choices=FAULTS, read_only=True),
        ParamSpec("emulated_fault_after", 0.0, "emulated board: fault starts this long after start, s", lo=0.0,
                  hi=1e6, read_only=True),
        ParamSpec("emulated_trace", "", "emulated board: append every output change to this file (JSON lines)",
                  read_only=True),
    ]


def _limits(v: dict) -> safety.SafetyLimits:
    return safety.SafetyLimits(voltage_limit=v["voltage_limit"], command_timeout=v["command_timeout"],
                               pitch_limit=v["pitch_limit"], yaw_limit=v["yaw_limit"],
                               current_limit=v["current_limit"], stuck_volts=v["stuck_volts"],
                               stuck_time=v["stuck_time"]).validate()


class DriverNode(Node):
    def __init__(self, **kwargs):
        super().__init__(NODE_NAMES["driver"], **kwargs)
        self.live = LiveParams(self, driver_specs(), _limits)
        p = self.live.values
        self.limits = self.live.snapshot
        self.health = Health(self, hardware_id="aero2")
        self.period = 1.0 / p["rate_hz"]
        self.period_ns = int(round(1e9 / p["rate_hz"]))
        self.duration = p["duration"]
        self.wait_for = p["wait_for_subscribers"]
        self.command_wait = p["command_wait"]
        self.realtime_priority = p["realtime_priority"]
        self._velocity = DifferenceVelocity() if p["velocity_source"] == "difference" else None
        self.safety = safety.SafetyState()
        self._requests: deque = deque()  # actions for the loop thread (it owns the board and the state)
        self.declare_parameter("armed", False, ParameterDescriptor(
            description="amplifiers on and commands applied (refused while a trip is latched)"))
        self.add_on_set_parameters_callback(self._on_set_armed)
        self._lock = threading.Lock()
        self._cmd = (np.zeros(2), -1, None)  # (H, answered stamp, time of the sample it answers)
        self._arrived = 0.0  # when the last command arrived
        self._sample_times: dict[int, float] = {}  # stamp -> when its sample was taken (the last 100)
        self._answer = threading.Event()
        self._pub_ns = -1  # stamp of the last published measurement
        self._first_sample = None  # sample index of stamp 0
        self.samples = 0
        self.fresh = self.stale = self.overruns = 0
        self.finished = False
        self.exit_code = 0
        self.board_status = "opening"
        self._last_iteration = None
        self._supervised_at = None  # when _supervise last ran
        self._periods = Window()
        self._latency = Window()  # sample read -> its command arrived, s
        self._applied = np.zeros(2)
        self._armed_time = 0.0
        self._js = make_joint_state()
        self._last_sample = None

        make = EmulatedAero2Board if p["board"] == "emulated" else QuanserAero2Board
        emulation = {}
        if p["board"] == "emulated":
            emulation = {"case": p["emulated_case"], "fault": p["emulated_fault"],
                         "fault_after": p["emulated_fault_after"], "trace": p["emulated_trace"] or None}
        try:
            self.board = make(p["board_identifier"], p["rate_hz"], p["hil_watchdog_timeout"], **emulation)
            self.board.open()
        except BoardError as e:
            failed = self.board.close() if getattr(self, "board", None) is not None else []
            raise StartupError(f"heli_driver: cannot start the Aero 2 board: {e}"
                               + (f" (and while closing: {failed})" if failed else "")) from None
        self.board_status = "open"
        # the software watchdog's limit: as the HIL watchdog's (Python can pause for a few ms, so the
        # period itself would be too tight)
        self.stall_timeout = p["hil_watchdog_timeout"]
        self._pub_js = self.create_publisher(JointState, TOPICS["joint_states"], CONTROL_QOS)
        self._sub = self.create_subscription(Float64MultiArray, TOPICS["voltage_quantized"], self._on_command,
                                             CONTROL_QOS)
        self.create_service(SetBool, "~/arm", self._srv_arm)
        self.create_service(Trigger, "~/reset", self._srv_reset)
        self.create_service(Trigger, "~/zero_encoders", self._srv_zero)
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.01, self._supervise, clock=wall)
        self.health.periodic(1.0, self._diagnostics, clock=wall, in_slack=False)  # the loop has its own thread
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="aero2-loop", daemon=True)
        self._thread.start()
        if self.get_parameter("armed").value:
            self._requests.append(lambda: self._arm(True))

    # -- commands and requests (executor thread) ---------------------------------------------
    def _on_command(self, msg: Float64MultiArray) -> None:
        parsed = self.health.parse(TOPICS["voltage_quantized"], QUANTIZED.read, msg)
        if parsed is None:
            return
        h, ns = parsed
        arrived = time.monotonic()
        with self._lock:
            if ns <= self._cmd[1] or ns > self._pub_ns:
                return  # repeated, old, or answering a measurement never published
            # its age counts from the sample it answers: a command from a dead controller expires
            # command_timeout after the controller's last measurement, whatever was still in flight
            self._cmd = (h, ns, self._sample_times.get(ns, arrived))
            self._arrived = arrived
            if ns == self._pub_ns:
                self._answer.set()

    def _on_set_armed(self, params) -> SetParametersResult:
        result = SetParametersResult(successful=True)
        for p in params:
            if p.name != "armed":
                continue
            if p.type_ != Parameter.Type.BOOL:
                return SetParametersResult(successful=False, reason="armed must be a bool")
            if p.value and self.safety.trip:
                return SetParametersResult(successful=False,
                                           reason=f"tripped ({self.safety.trip}): call ~/reset first")
            self._requests.append(lambda on=p.value: self._arm(on))
        return result

    def _srv_arm(self, request, response):
        res = self.set_parameters([Parameter("armed", value=bool(request.data))])[0]
        response.success, response.message = res.successful, res.reason or ("armed" if request.data else "disarmed")
        return response

    def _srv_reset(self, request, response):
        s = self._last_sample
        if s is None:
            response.success, response.message = False, "no sample from the board yet"
            return response
        _state, refusal = safety.reset(self.safety, s.position, s.current, self.limits)
        if refusal:
            response.success, response.message = False, refusal
            return response
        self._requests.append(self._reset)
        response.success, response.message = True, "trip cleared; disarmed (arm to continue)"
        return response

    def _srv_zero(self, request, response):
        if self.safety.armed:
            response.success, response.message = False, "disarm before zeroing the encoders"
            return response
        self._requests.append(self.board.zero_encoders)
        response.success, response.message = True, "encoders zeroed: the current attitude is pitch = yaw = 0"
        return response

    # -- the loop (its own thread; the only user of the board) -------------------------------
    def _arm(self, on: bool) -> None:
        self.safety, refusal = safety.arm(self.safety, on)
        if refusal:
            self.get_logger().warning(f"arming refused: {refusal}")
            self.set_parameters([Parameter("armed", value=False)])
        else:
            self.get_logger().info("armed" if on else "disarmed")

    def _reset(self) -> None:
        s = self._last_sample
        self.safety, refusal = safety.reset(self.safety, s.position, s.current, self.limits)
        self.get_logger().info(f"reset refused: {refusal}" if refusal else "trip cleared, disarmed")

    def _publishing(self) -> bool:
        return (self.safety.armed and not self.safety.trip and self._pub_js.get_subscription_count() >= self.wait_for
                and self._sub.get_publisher_count() >= 1)

    def _run(self) -> None:
        ended = False
        try:
            self._loop()
            ended = True
        except BoardError as e:
            self.board_status = f"error: {e}"
            self.get_logger().error(f"board failure, outputs off: {e}")
            self.exit_code = 4
        finally:  # whatever ended the loop (a bug included: its traceback follows), the outputs go off
            if not ended and self.exit_code == 0:
                self.board_status = "driver loop crashed"
                self.exit_code = 5
            self._shutdown_board()
            self.finished = True

    def _loop(self) -> None:
        board = self.board
        led = None
        self._realtime()
        board.start()
        if not board.hardware_watchdog:
            self.board_status = "open, software watchdog"
            self.get_logger().warning(f"{board.watchdog_problem}: using the driver's software watchdog "
                                      f"(outputs off if the loop stalls for {self.stall_timeout * 1e3:.0f} ms)")
        self._last_iteration = time.monotonic()  # a board that never answers is caught by the supervisor
        clock = SampleClock(self.period)
        while not self._stop.is_set():
            sample = board.read()
            now = time.monotonic()
            if self._last_iteration is not None:
                self._periods.add(now - self._last_iteration)
            self._last_iteration = now
            sample_time, lag = clock.update(self.samples, now)
            if lag > self.period:
                self.overruns += 1  # behind the board: this iteration waits for nothing
            self.samples += 1
            self._last_sample = sample
            while self._requests:
                self._requests.popleft()()
            new = self.live.take()
            if new is not None:
                self.limits = new
            velocity = sample.velocity if self._velocity is None else self._velocity(sample.position, self.period)
            if self._publishing():
                if self._first_sample is None:
                    self._first_sample = self.samples
                ns = (self.samples - self._first_sample) * self.period_ns
                with self._lock:
                    self._pub_ns = ns
                    self._answer.clear()
                    self._sample_times[ns] = sample_time
                    self._sample_times.pop(ns - 100 * self.period_ns, None)
                self._pub_js.publish(fill_joint_state(self._js, ns, sample.position, velocity))
                self.health.published[TOPICS["joint_states"]] += 1
                wait = sample_time + self.command_wait - time.monotonic()
                if wait > 0:  # never past the sample's deadline, so the loop cannot fall behind
                    self._answer.wait(wait)
                if self._cmd[1] == ns:
                    self.fresh += 1
                    self._latency.add(self._arrived - sample_time)
                else:
                    self.stale += 1
                self._armed_time += self.period
            h, _ns, arrived = self._cmd
            self.safety, out = safety.step(self.safety, time.monotonic(), h, arrived, sample.position,
                                           sample.current, sample.counts, self._applied, self.limits,
                                           hold=self.period)
            if out.event and out.led == "tripped":
                self.get_logger().error(out.event)
            elif out.event:
                self.get_logger().info(out.event)
            try:
                self._apply(out)
            except WatchdogExpired as e:  # the loop was late: the board has put the outputs off
                board.recover_watchdog()
                self.safety = safety.latch(self.safety, f"HIL watchdog expired ({e})")
                self.get_logger().error(f"tripped: {self.safety.trip}")
                self._applied = np.zeros(2)
                out = safety.Output(np.zeros(2), False, "tripped")
            if out.led != led:
                board.set_led(LED[out.led])
                led = out.led
            if out.led == "tripped" and self.get_parameter("armed").value:
                self.set_parameters([Parameter("armed", value=False)])
            if self.duration > 0.0 and self._armed_time >= self.duration - 1e-9:
                self.get_logger().info(f"finished {self.duration:g} s of armed time")
                return

    def _realtime(self) -> None:
        """SCHED_FIFO for this thread when ``realtime_priority`` > 0.  Off by default: on this project's
        2-core machine the emulated graph had 5-9 % stale commands with it against 1-2 % without (the
        loop thread then competes with the controller's process for the same cores)."""
        if self.realtime_priority <= 0:
            return
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.realtime_priority))
            self.get_logger().info(f"board loop at SCHED_FIFO priority {self.realtime_priority}")
        except (PermissionError, OSError) as e:
            self.get_logger().warning(f"no real-time priority for the board loop ({e}): give the user rtprio "
                                      f"(README, \"Running on the Aero 2\") or set realtime_priority 0")

    def _apply(self, out: safety.Output) -> None:
        board = self.board
        if out.amplifiers != board.amplifiers:
            if out.amplifiers:
                board.write(np.zeros(2))  # enable with 0 V on the outputs, then watch the loop
                board.start_watchdog()
            board.enable(out.amplifiers)
        board.write(out.volts)
        self._applied = out.volts

    def _shutdown_board(self) -> None:
        with self._lock:
            if not self.board.is_open:
                return
            failed = self.board.close()
        if failed:
            self.get_logger().error(f"while closing the board: {failed}")
        self.board_status = "closed" if not failed else f"closed with errors: {failed}"

    # -- supervision (executor thread) ----------------------------------------------------
    def _supervise(self) -> None:
        if self.finished or self._stop.is_set():
            return
        now = time.monotonic()
        last_look, self._supervised_at = self._supervised_at, now
        if last_look is not None and now - last_look > self.stall_timeout:
            return  # this thread was held up as long as the loop: the whole process stalled, not the board
        if safety.overdue(now, self._last_iteration, self.stall_timeout):
            what = ("the HIL watchdog turns the outputs off" if self.board.hardware_watchdog
                    else "software watchdog: writing 0 V and disabling the amplifiers")
            self.get_logger().error(f"the board stopped answering (no sample for {self.stall_timeout * 1e3:.0f} ms)"
                                    f": {what}; stopping")
            self.board_status = "hung"
            self.exit_code = 4
            self.finished = True
            if not self.board.hardware_watchdog:
                try:
                    self.board.write(np.zeros(2))
                    self.board.enable(False)
                except BoardError as e:
                    self.get_logger().error(f"software watchdog could not write: {e}")

    def _diagnostics(self) -> None:
        rate = 1.0 / self._periods.mean() if len(self._periods) else 0.0
        values = {"board": self.board_status, "armed": self.safety.armed, "trip": self.safety.trip or "-",
                  "samples": self.samples, "loop_rate_hz": rate, "overruns": self.overruns,
                  "board_overflows": self.board.overflows() if self.board.is_open else -1,
                  "fresh": self.fresh, "stale": self.stale,
                  "stale_fraction": self.stale / max(self.fresh + self.stale, 1),
                  "command_watchdog_expiries": self.safety.holding_events, "command_faults": self.safety.faults,
                  "hil_watchdog": "on" if self.board.hardware_watchdog else "software",
                  "applied_V_p": float(self._applied[0]), "applied_V_y": float(self._applied[1]),
                  "sim_time": self._armed_time, "steps": max(self.samples - (self._first_sample or self.samples), 0)}
        values.update(self._periods.summary_ms("period"))
        values.update(self._latency.summary_ms("latency"))
        level = DiagnosticStatus.ERROR if self.safety.trip or self.exit_code else None
        self.health.publish(values, level=level, message=self.safety.trip or self.board_status)

    def on_shutdown(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        if self._thread.is_alive():  # stuck in a read: close from here (the loop returns once the task stops)
            self._shutdown_board()
        self._diagnostics()


main = main_for(DriverNode)

if __name__ == "__main__":
    main()
