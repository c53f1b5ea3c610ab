"""The Aero 2's read -> safety -> write loop, free of ROS (ros2_control's hardware interface).

:class:`BoardLoop` owns the board, the safety state and the loop's timing; it runs on its own
thread, the only user of the board:

    read the sample (blocks until the board's clock ticks); behind the board (a newer sample is
    already in its buffer), take the newest instead: an old sample's answer would be late anyway,
    and answering every buffered one keeps the loop behind for as long as the backlog lasts
    publish the measurement (through the node's callback), wait up to ``command_wait`` after the
    sample for the command answering it
    safety.step(...)  ->  amplifiers, 0 V, the controlled stop's brake or the clamped command, LED
    write (reloads the HIL watchdog)

The node (``driver_node.py``) wires it to topics, parameters and services: it hands in commands
(:meth:`command`), requests (arm, reset, zero: run by the loop between two samples), new safety
limits (``take_limits``), calls :meth:`supervise` from a timer, and publishes what
:meth:`diagnostics` returns.  Stamps are board time, ``k / rate_hz`` from the first published
sample, so a re-arm after a disarm shows as a gap (the controller then restarts).

Every way out of the loop (end of ``duration``, a trip during a run with a ``duration`` unless
``end_on_trip`` is off, :meth:`stop`, a board error, a bug) ends in ``Aero2Board.close()``: 0 V,
amplifiers off, LED red, task stopped, board closed.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np

from heli_nodekit.exit_codes import Exit
from heli_nodekit.stats import Window

from . import safety
from .board import LED, Aero2Board, BoardError, DifferenceVelocity, SampleClock, WatchdogExpired

__all__ = ["BoardLoop", "LoopHooks"]


@dataclass
class LoopHooks:
    """What the loop needs from its node (all called on the loop thread except ``log``, any thread)."""

    publish: Callable[[int, np.ndarray, np.ndarray], None]  # (stamp ns, position, velocity)
    may_publish: Callable[[], bool]  # enough subscribers and a command publisher
    log: Callable[[str, str], None]  # (level: info | warning | error, text)
    take_limits: Callable[[], safety.SafetyLimits | None]  # a new limits snapshot, once, or None
    disarmed: Callable[[], None] = lambda: None  # the loop disarmed itself (a refusal or a trip)
    written: Callable[[], None] = lambda: None  # the step's output is on the board (the rest of its work may go)
    #: every ``rig_every``-th sample, armed or not: (position, velocity) for a person watching the rig
    rig_state: Callable[[np.ndarray, np.ndarray], None] = lambda position, velocity: None


class BoardLoop:
    """The driver's loop on ``board`` (opened by the caller); :meth:`start` runs it on its own thread."""

    def __init__(self, board: Aero2Board, limits: safety.SafetyLimits, hooks: LoopHooks, *, rate_hz: float,
                 command_wait: float, duration: float = 0.0, stall_timeout: float = 0.1,
                 velocity_source: str = "tachometer", realtime_priority: int = 0, end_on_trip: bool = True,
                 lock_memory: bool = False, cpus: tuple[int, ...] = (), command_source: str = "",
                 rig_every: int = 10):
        self.board = board
        self.rig_every = max(int(rig_every), 1)
        self.limits = limits
        self.hooks = hooks
        self.period = 1.0 / rate_hz
        self.period_ns = int(round(1e9 / rate_hz))
        self.command_wait = command_wait
        self.duration = duration
        self.end_on_trip = end_on_trip and duration > 0.0  # a run of a given length ends on a trip
        # the software watchdog's limit: as the HIL watchdog's (Python can pause for a few ms, so the
        # period itself would be too tight)
        self.stall_timeout = stall_timeout
        self.realtime_priority = realtime_priority
        self.lock_memory = lock_memory
        self.cpus = tuple(cpus)
        self.command_source = command_source  # words for a command-loss trip (safety.step's source)
        self._velocity = DifferenceVelocity() if velocity_source == "difference" else None
        self.safety = safety.SafetyState()
        self._requests: deque = deque()  # actions for the loop thread (it owns the board and the state)
        self._lock = threading.Lock()
        self._cmd = (np.zeros(2), -1, None)  # (H, answered stamp, time of the sample it answers)
        self._arrived = 0.0  # when the last command arrived
        self._sample_times: dict[int, float] = {}  # stamp -> when its sample was taken (the last 100)
        self._answer = threading.Event()
        self._pub_ns = -1  # stamp of the last published measurement
        self._first_sample = None  # sample index of stamp 0
        self.samples = 0
        self.fresh = self.stale = self.overruns = 0
        self.skipped = 0  # armed samples passed over for a newer one (counted as stale too)
        self.finished = False
        self.exit_code = 0
        self.board_status = "open"
        self._last_iteration = None
        self._supervised_at = None  # when supervise() last ran
        self._process_resumed_at = 0.0  # when supervise() last found the whole process had stalled
        self._periods = Window()
        self._latency = Window()  # sample read -> its command arrived, s (fresh commands)
        # the deadline budget, each from the sample's time: measurement published; every answer's arrival,
        # late ones included (what command_wait is chosen from); the command written to the board
        self._published = Window()
        self._answers = Window()
        self._written = Window()
        self._applied = np.zeros(2)
        self._armed_time = 0.0
        self.last_sample = None
        self._sampled = threading.Event()  # set at the first sample
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="aero2-loop", daemon=True)

    # -- from the node (any thread) ------------------------------------------------------------
    def start(self) -> None:
        """Run the loop on its thread (once: a later call, or one after :meth:`stop`, does nothing)."""
        with self._lock:
            if self._thread.ident is None and not self._stop.is_set():
                self._thread.start()

    def stop(self, timeout: float = 1.0) -> None:
        """End the loop: stop the board's task (a blocked read returns), join the loop's thread, which closes the
        board on its way out (0 V, amplifiers off, task deleted, closed: board.py's shutdown sequence).  Only a
        loop that does not come back within ``timeout`` (a board that never returns from a read) has its board
        closed from this thread: 0 V then matters more than the undocumented thread-safety of the card."""
        self._stop.set()
        self.board.stop_task()
        if self._thread.is_alive():
            self._thread.join(timeout=timeout)
        if self._thread.is_alive() or not self._thread.ident:  # hung in a read, or never started
            self._shutdown_board()

    def request(self, action: Callable[[], None]) -> None:
        """Run ``action`` on the loop thread before the next sample is used."""
        self._requests.append(action)

    def command(self, h, ns: int, arrived: float) -> None:
        """A quantized command ``h`` answering the measurement stamped ``ns``, received at ``arrived``."""
        with self._lock:
            if ns <= self._cmd[1] or ns > self._pub_ns:
                return  # repeated, old, or answering a measurement never published
            # its age counts from the sample it answers: a command from a dead controller expires
            # command_timeout after the controller's last measurement, whatever was still in flight
            self._cmd = (h, ns, self._sample_times.get(ns, arrived))
            self._arrived = arrived
            if ns in self._sample_times:
                self._answers.add(arrived - self._sample_times[ns])
            if ns == self._pub_ns:
                self._answer.set()

    def arm(self, on: bool) -> str:
        """Arm or disarm (loop thread: through :meth:`request`); returns the refusal ("" if none)."""
        self.safety, refusal = safety.arm(self.safety, on)
        if refusal:
            self.hooks.log("warning", f"arming refused: {refusal}")
            self.hooks.disarmed()
        else:
            self.hooks.log("info", "armed" if on else "disarmed")
        return refusal

    def set_armed(self, on: bool, timeout: float) -> str:
        """Arm or disarm from another thread and wait until the loop has done it (it does before its next step:
        within a board period): the refusal, or why it did not happen ("" once done)."""
        done, answer = threading.Event(), []
        if not self.finished:
            self.request(lambda: (answer.append(self.arm(on)), done.set()))
        if not done.wait(timeout):
            return ("the board loop has ended" if self.finished
                    else f"the board loop did not take the request within {timeout:g} s")
        return answer[0]

    def wait_for_sample(self, timeout: float) -> bool:
        """The loop has read a sample (at most ``timeout`` s from now): the board answers."""
        return self._sampled.wait(timeout)

    @property
    def failed(self) -> bool:
        """The loop ended on a board failure, a hung board or a crash (not a trip, not its duration)."""
        return self.exit_code in (Exit.BOARD, Exit.LOOP_CRASH)

    def trip(self, reason: str) -> None:
        """Latch a trip from outside the board (loop thread: through :meth:`request`): 0 V, amplifiers off."""
        if not self.safety.trip:
            self.safety = safety.latch(self.safety, reason)
            self.hooks.log("error", f"tripped: {reason}")

    def reset_refusal(self) -> str:
        """Why a reset would be refused now ("" if it would not)."""
        s = self.last_sample
        if s is None:
            return "no sample from the board yet"
        return safety.reset(self.safety, s.position, s.current, self.limits)[1]

    def reset(self) -> None:
        """Clear a latched trip if its cause is gone (loop thread: through :meth:`request`)."""
        s = self.last_sample
        self.safety, refusal = safety.reset(self.safety, s.position, s.current, self.limits)
        self.hooks.log("info", f"reset refused: {refusal}" if refusal else "trip cleared, disarmed")

    # -- the loop (its own thread) -----------------------------------------------------------
    def _run(self) -> None:
        ended = False
        try:
            self._loop()
            ended = True
        except BoardError as e:
            if self._stop.is_set():  # stop() stopped the task under a read: the end asked for
                ended = True
                return
            self.board_status = f"error: {e}"
            self.hooks.log("error", f"board failure, outputs off: {e}")
            self.exit_code = Exit.BOARD
        finally:  # whatever ended the loop (a bug included: its traceback follows), the outputs go off
            if not ended and self.exit_code == 0:
                self.board_status = "driver loop crashed"
                self.exit_code = Exit.LOOP_CRASH
            self._shutdown_board()
            self.finished = True

    def _loop(self) -> None:
        board, hooks = self.board, self.hooks
        led = None
        self._realtime()
        board.start()
        if not board.hardware_watchdog:
            self.board_status = "open, software watchdog"
            hooks.log("warning", f"{board.watchdog_problem}: using the driver's software watchdog "
                                 f"(outputs off if the loop stalls for {self.stall_timeout * 1e3:.0f} ms)")
        self._last_iteration = time.monotonic()  # a board that never answers is caught by supervise()
        clock = SampleClock(self.period)
        while not self._stop.is_set():
            try:
                sample, now, sample_time = self._newest(clock)
            except WatchdogExpired as e:  # the card refused the read: the same trip as a refused write
                self._expired(e)
                if self._ends_on_trip():
                    return
                continue
            if self._armed_done():  # the armed time ran out while passing over samples: no step beyond it
                hooks.log("info", f"finished {self.duration:g} s of armed time")
                return
            if self._last_iteration is not None:
                self._periods.add(now - self._last_iteration)
            self._last_iteration = now
            self.samples += 1
            self.last_sample = sample
            if not self._sampled.is_set():  # a flag's read; set() takes a lock: once, not every step
                self._sampled.set()
            while self._requests:
                self._requests.popleft()()
            new = hooks.take_limits()
            if new is not None:
                self.limits = new
            velocity = sample.velocity if self._velocity is None else self._velocity(sample.position, self.period)
            if self.samples % self.rig_every == 0:
                hooks.rig_state(sample.position, velocity)
            measured = self.safety.armed and not self.safety.trip and hooks.may_publish()
            if measured:
                self._measure(sample, velocity, sample_time)
            h, _ns, arrived = self._cmd
            self.safety, out = safety.step(self.safety, time.monotonic(), h, arrived, sample.position,
                                           sample.current, sample.counts, self._applied, self.limits,
                                           hold=self.period, source=self.command_source, velocity=velocity)
            if out.event:
                hooks.log("error" if out.led == "tripped" else "info", out.event)
            try:
                self._apply(out)
                if measured:
                    self._written.add(time.monotonic() - sample_time)
                hooks.written()
            except WatchdogExpired as e:  # the loop was late: the board has put the outputs off
                self._expired(e)
                led = "tripped"
                out = safety.Output(np.zeros(2), False, "tripped")
            if out.led != led:
                board.set_led(LED[out.led])
                led = out.led
            if out.led == "tripped" and self._ends_on_trip():
                return
            if self._armed_done():
                hooks.log("info", f"finished {self.duration:g} s of armed time")
                return

    def _armed_done(self) -> bool:
        """A run with a duration has had its armed time (a skipped sample counts: it passed armed)."""
        return self.duration > 0.0 and self._armed_time >= self.duration - 1e-9

    def _newest(self, clock: SampleClock):
        """The next sample, or behind the board the newest one in its buffer: ``(sample, read at, taken at)``."""
        sample = self.board.read()
        now = time.monotonic()
        sample_time, lag = clock.update(self.samples, now)
        if lag > self.period:
            self.overruns += 1  # behind the board: the next sample is due already
            if lag > self.board.watchdog_timeout and self.board.watchdog_expired():  # named before any other trip
                raise WatchdogExpired(f"the HIL watchdog had expired (the loop was {lag:.3f} s late): the board put "
                                      f"0 V out and the amplifiers off")
        while lag > self.period and not self._stop.is_set() and not self._armed_done():  # in the buffer: no wait
            self._skip(sample)
            sample = self.board.read()
            now = time.monotonic()
            sample_time, lag = clock.update(self.samples, now)
        return sample, now, sample_time

    def _expired(self, e: WatchdogExpired) -> None:
        """The one path of a watchdog expiry, whichever board call met it: regain the outputs (0 V and the
        amplifiers LOW written after the clear: board.recover_watchdog), latch the trip, LED tripped."""
        try:
            self.board.recover_watchdog()
        finally:  # even if the clear failed: latched, and the node told (the close then tries 0 V again)
            self.safety = safety.latch(self.safety, f"HIL watchdog expired ({e})")
            self.hooks.log("error", f"tripped: {self.safety.trip}")
            self._applied = np.zeros(2)
        self.board.set_led(LED["tripped"])

    def _ends_on_trip(self) -> bool:
        """After a trip: tell the node (disarmed); a run with a duration ends here (Exit.TRIPPED)."""
        self.hooks.disarmed()
        if self.end_on_trip:
            self.hooks.log("error", f"the run ends: tripped ({self.safety.trip})")
            self.exit_code = Exit.TRIPPED
            return True
        return False

    def _skip(self, sample) -> None:
        """Pass over ``sample`` for a newer one: its time passes (armed: as a sample without a fresh command),
        the difference velocity still sees its position; the newest sample is the one checked and answered."""
        self.samples += 1
        if self._velocity is not None:
            self._velocity(sample.position, self.period)
        if self.safety.armed and not self.safety.trip:
            self.skipped += 1
            self.stale += 1
            self._armed_time += self.period

    def _measure(self, sample, velocity, sample_time: float) -> None:
        """Publish the measurement, then wait (never past the sample's deadline) for its command."""
        if self._first_sample is None:
            self._first_sample = self.samples
        ns = (self.samples - self._first_sample) * self.period_ns
        with self._lock:
            self._pub_ns = ns
            self._answer.clear()
            self._sample_times[ns] = sample_time
            self._sample_times.pop(ns - 100 * self.period_ns, None)
        self.hooks.publish(ns, sample.position, velocity)
        self._published.add(time.monotonic() - sample_time)
        wait = sample_time + self.command_wait - time.monotonic()
        if wait > 0:  # never past the sample's deadline, so the loop cannot fall behind
            self._answer.wait(wait)
        # fresh: this sample's command, there by the deadline (composed, the answer comes within the publish
        # call, so a step that started late is late as a whole: it counts as stale too)
        if self._cmd[1] == ns and self._arrived - sample_time <= self.command_wait:
            self.fresh += 1
            self._latency.add(self._arrived - sample_time)
        else:
            self.stale += 1
        self._armed_time += self.period

    def _realtime(self) -> None:
        """The opt-in real-time settings of this thread (heli_driver.realtime; off by default: on a machine
        with few cores a SCHED_FIFO loop thread competes with the controller's process)."""
        from .realtime import apply_realtime

        apply_realtime(self.realtime_priority, self.lock_memory, self.cpus, self.hooks.log)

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
            self.hooks.log("error", f"while closing the board: {failed}")
        self.board_status = "closed" if not failed else f"closed with errors: {failed}"

    # -- supervision (the node's timer) ------------------------------------------------------
    #: While disarmed (0 V, amplifiers off) a stall moves nothing: the supervisor waits this long.
    DISARMED_STALL = 1.0

    def supervise(self) -> None:
        """The software check that the board still answers: a loop without a sample for
        ``stall_timeout`` (``DISARMED_STALL`` while disarmed: nothing is applied, and a busy start-up
        can hold the loop thread for a moment) ends the driver (Exit.BOARD); without a HIL watchdog, it
        writes 0 V itself."""
        if self.finished or self._stop.is_set():
            return
        now = time.monotonic()
        last_look, self._supervised_at = self._supervised_at, now
        if last_look is not None and now - last_look > self.stall_timeout:
            self._process_resumed_at = now  # held up as long as the loop: the whole process stalled, not the board
            return
        limit = self.stall_timeout if self.safety.armed else max(self.stall_timeout, self.DISARMED_STALL)
        # after a stall of the whole process the loop gets its own stall_timeout to answer (it is meeting the
        # HIL watchdog's expiry, the trip that names it)
        last = None if self._last_iteration is None else max(self._last_iteration, self._process_resumed_at)
        if safety.overdue(now, last, limit):
            what = ("the HIL watchdog turns the outputs off" if self.board.hardware_watchdog
                    else "software watchdog: writing 0 V and disabling the amplifiers")
            self.hooks.log("error", f"the board stopped answering (no sample for {limit * 1e3:.0f} ms): {what}; "
                                    f"stopping")
            self.board_status = "hung"
            self.exit_code = Exit.BOARD
            self.finished = True
            if not self.board.hardware_watchdog:
                try:
                    self.board.write(np.zeros(2))
                    self.board.enable(False)
                except BoardError as e:
                    self.hooks.log("error", f"software watchdog could not write: {e}")

    def diagnostics(self) -> dict:
        """The loop's figures for /diagnostics."""
        rate = 1.0 / self._periods.mean() if len(self._periods) else 0.0
        values = {"board": self.board_status, "armed": self.safety.armed, "trip": self.safety.trip or "-",
                  "samples": self.samples, "loop_rate_hz": rate, "overruns": self.overruns, "skipped": self.skipped,
                  "board_overflows": self.board.overflows() if self.board.is_open else -1,
                  "fresh": self.fresh, "stale": self.stale,
                  "stale_fraction": self.stale / max(self.fresh + self.stale, 1),
                  "command_watchdog_expiries": self.safety.holding_events, "command_faults": self.safety.faults,
                  "hil_watchdog": "on" if self.board.hardware_watchdog else "software",
                  "applied_V_p": float(self._applied[0]), "applied_V_y": float(self._applied[1]),
                  "sim_time": self._armed_time, "steps": self.fresh + self.stale - self.skipped,  # published
                  "voltage_limit_V": self.limits.voltage_limit}
        s = self.last_sample
        if s is not None:  # the attitude and currents now, armed or not (heli status, the rig check)
            values.update({"pitch_rad": float(s.position[0]), "yaw_rad": float(s.position[1]),
                           "current_A_0": float(s.current[0]), "current_A_1": float(s.current[1])})
        for i, note in enumerate(self.board.notes):
            values[f"note_{i}"] = note
        values.update(self._periods.summary_ms("period"))
        values.update(self._latency.summary_ms("latency"))
        # the deadline budget (from the sample): published, answered (every answer, late ones too), written
        values.update(self._published.summary_ms("published", with_max=True))
        values.update(self._answers.summary_ms("answered", with_max=True))
        values.update(self._written.summary_ms("written", with_max=True))
        return values
