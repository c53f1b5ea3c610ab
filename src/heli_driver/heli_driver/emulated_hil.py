"""An emulated Quanser Aero 2 HIL card: the calls of ``quanser.hardware.HIL`` the driver uses, with
their arguments and dtypes checked, backed by heli_sim's model in real (wall-clock) time.

What it emulates (facts: Quanser Aero 2 user manual and HIL API documentation):

- ``open("quanser_aero2_usb", "0")``; another board type or identifier raises
  QERR_BOARD_NOT_FOUND (-108), a second open of the same board -1073;
- encoders 0-3 in counts (pitch 2880, yaw 4096 counts/rev, motors 2048), zeroed by
  ``set_encoder_counts``; other channels 14000-14003 = tachometers in counts/s (both as
  heli_sim.sensor models the rig's: counts of the true angle, the period-measuring tachometer);
  analog in 0/1 = a motor current estimate; LEDs 11000-11002;
- analog out 0/1 = motor voltages, effective only while digital out 0/1 (the amplifier
  enables) are high, clipped to +/-24 V as the amplifier does; the plant integrates with
  the applied voltages held between writes (piecewise RK4 at the instants of the calls);
  the model's time starts when the amplifiers are first enabled, so the disturbance (49)
  comes 10 s into the run as in the batch, and the helicopter rests level until then;
- a task reader on HARDWARE_CLOCK_0 that produces one sample per period into a buffer of
  ``samples_in_buffer`` (OVERWRITE_ON_OVERFLOW drops the oldest); ``task_read`` blocks
  until a sample is there, which paces the caller's loop;
- the watchdog: expiration states set before ``watchdog_start``; not reloaded within the
  timeout -> analog outputs to their expiration state, digital outputs low, LEDs blue, and
  every output write is refused until ``watchdog_clear`` (Quanser documents no code for a call refused while
  protected: the emulator's own, :data:`EMULATOR_PROTECTED`, is outside Quanser's list).  Where Quanser documents
  the behaviour, the emulator follows it, each switchable so a test can take both branches:
  ``clear_restores`` (default on: ``watchdog_clear`` "restores the hardware to its state prior to the watchdog
  timer expiring, if possible", hil.py -- the amplifiers may come back on), ``reads_blocked`` (``task_read`` is
  refused while protected too: the card "prevents further access to the hardware"), ``led_expiry_refused`` (the
  LED's expiration state refused: hil.py says no card supports it), ``watchdog`` = ``"none"`` (every watchdog call
  "not supported": -599 for the clear, -596 for the stop, -595 for the rest) or ``"no_clear"`` (only the clear
  unsupported), ``left_expired`` (a previous process left the board expired: the state persists across ``open``,
  as on a card that was not power-cycled; so does an expired board closed without a clear in this process);
- faults (``fault``, ``fault_after`` s after the amplifiers are first enabled — armed — on
  the board's clock): ``stuck_encoder``
  (counts and tachometers freeze), ``failing_reads`` (``task_read`` raises),
  ``hung_board`` (``task_read`` never returns while the board is open).

A person at the rig (the rig check, the first-run checklist): ``hand_to(pitch, yaw)`` holds the body at an
attitude (the model's angles follow the hand, rates zero) until ``release()``; ``hand`` is the same as a script
of timed holds from ``open`` (:func:`parse_hand_script`: ``"1.0=0.2,0;2.5=0,0.4;4=release"``).  ``wiring``
emulates a miswired rig (:data:`WIRINGS`): swapped encoder cables, an inverted pitch motor, an inverted yaw
encoder -- what the rig check must catch and name.

Calls the driver must never make are recorded in ``violations`` (the card's thread-safety is not documented, so
the driver must not rely on it): a ``task_delete`` or ``close`` while another thread is inside ``task_read``, a call
on a deleted task, an I/O call on a closed board.

Every buffer must have exactly the C element type the real wrapper reinterprets it as
(channels uint32, encoder counts int32, digital writes int8, watchdog digital states
int32, analog and other float64): the real wrapper would silently read garbage, so the
emulator refuses a wrong dtype loudly (TypeError).  ``trace`` (a path) gets one JSON line
per output change, stamped with CLOCK_MONOTONIC ns, so another process can watch the outputs;
a thread of its own writes the file (within 10 ms), never the caller holding the board's lock
(a file write can block; the board's watchdog must not wait behind it).
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from heli_sim.model import VOLTAGE_LIMIT, rk4_step
from heli_sim.presets import make_plant
from heli_sim.sensor import SENSORS, Sensor, encoder_counts

from .board import Aero2Board
from .hil_facts import (BOARD_TYPE, ENCODER_COUNTS, HARDWARE_CLOCK_0, LEDS, QERR_BOARD_ALREADY_OPEN,
                        QERR_BOARD_NOT_FOUND, QERR_DIGITAL_EXPIRATION_STATE_TRISTATE_INVALID, QERR_HIL_WATCHDOG_CLEAR,
                        QERR_HIL_WATCHDOG_STOP, TACHOMETER_BASE)

__all__ = ["EmulatedHIL", "EmulatedHILError", "EmulatedAero2Board", "FAULTS", "WIRINGS", "parse_hand_script"]

FAULTS = ("", "stuck_encoder", "failing_reads", "hung_board")
#: Ways to wire an Aero 2 wrongly that a rig check must find (the module docstring).
WIRINGS = ("correct", "swapped_encoders", "inverted_pitch_motor", "inverted_yaw_encoder")
WATCHDOG_SUPPORT = ("full", "no_clear", "none")
#: The emulator's own code for a call refused while the watchdog's protection holds (Quanser documents none) and
#: for a call on a board that is not open (Quanser has no QERR_NOT_OPEN): outside Quanser's list, on purpose.
EMULATOR_PROTECTED = -100001
EMULATOR_NOT_OPEN = -100002
EMULATOR_FAILED_READ = -100003
_WATCHDOG_UNSUPPORTED = -595  # in Quanser's "watchdog function not supported" range 595-599
_STEP = 0.002  # longest RK4 step of the emulated plant, s
_OHMS_EFFECTIVE = 18.0 / 0.54  # current estimate: nominal 0.54 A at 18 V with the rotor at speed (UM Table 2)
_TACHO = {TACHOMETER_BASE + n: n for n in ENCODER_COUNTS}
_LEDS = tuple(int(c) for c in LEDS)
_OPEN_BOARDS: set[str] = set()  # identifiers open in this process (the real driver's semaphore)
_LEFT_EXPIRED: set[str] = set()  # boards closed while expired and not cleared: still protected at the next open


def parse_hand_script(text: str) -> list[tuple[float, tuple[float, float] | None]]:
    """``"T=PITCH,YAW;T=release;..."`` (s from open, rad) as ``[(t, (pitch, yaw) or None)]``, in time order."""
    steps = []
    for part in (p.strip() for p in text.split(";")):
        if not part:
            continue
        t, sep, what = part.partition("=")
        try:
            at = float(t)
            hold = None if what.strip() == "release" else tuple(float(v) for v in what.split(","))
        except ValueError:
            hold = ()
        if not sep or hold == () or (hold is not None and len(hold) != 2) or not at >= 0.0:
            raise ValueError(f"a hand script is T=PITCH,YAW or T=release, ';'-separated (s, rad); got {part!r}")
        steps.append((at, hold))
    return sorted(steps, key=lambda s: s[0])


class EmulatedHILError(Exception):
    """Like ``quanser.hardware.HILError``: ``error_code`` is the negative C return value."""

    def __init__(self, error_code: int, text: str = ""):
        super().__init__(f"HIL error {error_code}: {text}")
        self.error_code = error_code
        self._text = text

    def get_error_message(self) -> str:
        return self._text


def _check(name: str, arr, dtype, n: int | None = None) -> np.ndarray:
    if not isinstance(arr, np.ndarray) or arr.dtype != np.dtype(dtype):
        got = arr.dtype if isinstance(arr, np.ndarray) else type(arr).__name__
        raise TypeError(f"{name} must be a numpy array of {np.dtype(dtype).name}, got {got}")
    if n is not None and arr.size < n:
        raise TypeError(f"{name} has {arr.size} elements, the call says {n}")
    return arr


@dataclass
class _Task:
    samples_in_buffer: int
    analog: np.ndarray
    encoder: np.ndarray
    digital: np.ndarray | None
    other: np.ndarray
    mode: int = 0
    period: float = 0.0
    next_due: float = 0.0
    running: bool = False
    overflows: int = 0
    buffer: deque = field(default_factory=deque)


class _TraceWriter:
    """The trace file, appended to by a thread of its own (the board's calls only queue the lines)."""

    def __init__(self, path: str):
        self._file = open(path, "a")
        self._lines: deque[str] = deque()
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._run, name="emulated-hil-trace", daemon=True)
        self._thread.start()

    def write(self, line: str) -> None:
        self._lines.append(line)

    def _drain(self) -> None:
        out = []
        while self._lines:
            out.append(self._lines.popleft())
        if out:
            self._file.write("".join(out))
            self._file.flush()

    def _run(self) -> None:
        while not self._done.wait(0.01):
            self._drain()

    def close(self) -> None:
        self._done.set()
        self._thread.join(5.0)
        self._drain()
        self._file.close()


class EmulatedHIL:
    """An Aero 2 on the bench that exists only in this process (see the module docstring)."""

    def __init__(self, case: int = 2, disturbance_amplitude: float | None = None, preset: str = "aero2",
                 fault: str = "", fault_after: float = 0.0, trace: str | None = None, record_calls: bool = False,
                 clock=time.monotonic, clear_restores: bool = True, reads_blocked: bool = False,
                 led_expiry_refused: bool = False, watchdog: str = "full", left_expired: bool = False,
                 wiring: str = "correct", hand: str = ""):
        if fault not in FAULTS:
            raise ValueError(f"fault must be one of {FAULTS}, got {fault!r}")
        if wiring not in WIRINGS:
            raise ValueError(f"wiring must be one of {WIRINGS}, got {wiring!r}")
        self.wiring = wiring
        self._hand: tuple[float, float] | None = None  # the attitude a person holds the body at
        self._hand_script = parse_hand_script(hand)
        if watchdog not in WATCHDOG_SUPPORT:
            raise ValueError(f"watchdog must be one of {WATCHDOG_SUPPORT}, got {watchdog!r}")
        self.clear_restores, self.reads_blocked = clear_restores, reads_blocked
        self.led_expiry_refused, self.watchdog = led_expiry_refused, watchdog
        self.left_expired = left_expired
        self.violations: list[str] = []  # calls the driver must never make (module docstring)
        self._reading = 0  # threads inside task_read
        self._before_expiry: tuple[np.ndarray, np.ndarray] | None = None  # outputs an expiry replaced
        self.plant = make_plant(preset, case, disturbance_amplitude)  # a lab's identified rig, or Quanser's numbers
        self.fault, self.fault_after = fault, fault_after
        self._clock = clock
        self._trace = _TraceWriter(trace) if trace else None
        self._lock = threading.RLock()
        self.record_calls = record_calls
        self.calls: list[tuple] = []  # with record_calls: (name, {argument: dtype or value}), for the tests
        self.identifier: str | None = None
        self.x = np.zeros(4)  # pitch, yaw, rates: the helicopter starts level and at rest
        self._sensor = Sensor(SENSORS["aero2"])  # the encoders' counts and the software tachometers
        self.t_model = 0.0  # model time of self.x (s since open)
        self._t_run: float | None = None  # t_model when the amplifiers were first enabled
        self._armed_at: float | None = None  # ... on the board's clock (faults count from there)
        self.samples_read = 0  # samples the driver has taken from the task (the trace's "sample")
        self.wd_reloaded = 0.0  # when the watchdog was last reloaded (board clock)
        self._t0 = 0.0
        self.analog_out = np.zeros(2)
        self.digital_out = np.zeros(2, dtype=np.int8)
        self.led = np.zeros(3)
        self.offsets = np.zeros(4, dtype=np.int64)  # counts at zeroing
        self._frozen: np.ndarray | None = None
        self.task: _Task | None = None
        self.wd_timeout = 0.0
        self.wd_deadline = math.inf
        self.wd_expired = False
        self.wd_analog = None
        self.wd_digital = None
        self.wd_other = None

    # -- bookkeeping ------------------------------------------------------------------------
    def _log(self, name: str, **args) -> None:
        if self.record_calls:
            self.calls.append((name, args))

    def _emit(self, event: str, board_s: float | None = None, reloaded_s: float | None = None, **extra) -> None:
        """A trace line: ``t_ns`` when written (wall), ``board_ns`` when it happened on the emulated
        board's own clock (a watchdog expiry is placed at its deadline, however late the emulation got
        there), ``sample`` how many samples the driver had read by then."""
        if self._trace is not None:
            board = self._clock() if board_s is None else board_s
            line = {"t_ns": time.monotonic_ns(), "board_ns": int(board * 1e9), "event": event,
                    "sample": self.samples_read, "analog": self.analog_out.tolist(),
                    "digital": self.digital_out.tolist(), "led": self.led.tolist()}
            if reloaded_s is not None:  # a watchdog expiry: when the watchdog was last reloaded
                line["reloaded_ns"] = int(reloaded_s * 1e9)
            line.update(extra)
            self._trace.write(json.dumps(line) + "\n")

    def _require_open(self, name: str = "") -> None:
        if self.identifier is None:
            if name:
                self.violations.append(f"{name} on a closed board")
            raise EmulatedHILError(EMULATOR_NOT_OPEN, "the board is not open")

    def _watchdog_supported(self, name: str) -> None:
        if self.watchdog == "none" or (self.watchdog == "no_clear" and name == "watchdog_clear"):
            code = {"watchdog_clear": -QERR_HIL_WATCHDOG_CLEAR, "watchdog_stop": -QERR_HIL_WATCHDOG_STOP}.get(
                name, _WATCHDOG_UNSUPPORTED)
            raise EmulatedHILError(code, f"{name} is not supported by this card")

    def hand_to(self, pitch: float, yaw: float) -> None:
        """A person holds the body at (pitch, yaw), rad, until :meth:`release`."""
        with self._lock:
            if self.identifier is not None:
                self._now()
            self._hand = (float(pitch), float(yaw))
            self.x[:] = [self._hand[0], self._hand[1], 0.0, 0.0]

    def release(self) -> None:
        with self._lock:
            if self.identifier is not None:
                self._now()
            self._hand = None

    def _follow_script(self, now: float) -> None:
        while self._hand_script and self._hand_script[0][0] <= now:
            _t, hold = self._hand_script.pop(0)
            self._hand = hold
            if hold is not None:
                self.x[:] = [hold[0], hold[1], 0.0, 0.0]

    def expire_now(self) -> None:
        """The watchdog expires at once (a test's stand-in for a loop that stalled past the timeout)."""
        with self._lock:
            if self.wd_timeout > 0 and not self.wd_expired:
                self.wd_deadline = self._clock()
                self._now()

    def _applied(self) -> tuple[float, float]:
        """The voltages on the motors: the analog outputs, clipped, where the amplifier is enabled (floats:
        the model's RK4 steps call this every step, and numpy's calls on 2-vectors cost more than the step)."""
        a, d = self.analog_out, self.digital_out
        front = min(max(float(a[0]), -VOLTAGE_LIMIT), VOLTAGE_LIMIT) if d[0] else 0.0
        return (-front if self.wiring == "inverted_pitch_motor" else front,
                min(max(float(a[1]), -VOLTAGE_LIMIT), VOLTAGE_LIMIT) if d[1] else 0.0)

    def _plant_time(self) -> float:
        """The model's own time: 0 when the amplifiers were first enabled (the run's start), so the
        disturbance (49) and its onset come as in a batch run; before that the helicopter rests."""
        return self.t_model - self._t_run if self._t_run is not None else -math.inf

    def _advance(self, until: float) -> None:
        """Integrate the model to wall time ``until`` (s since open) with the applied voltages held (a hand on
        the body holds its angles: only time passes)."""
        self._follow_script(until)
        if self._hand is not None:
            self.x[:] = [self._hand[0], self._hand[1], 0.0, 0.0]
            self.t_model = max(self.t_model, until)
            if self.wd_deadline < self._t0 + self.t_model:
                self._expire()
            return
        while self.t_model < until - 1e-9:
            h = min(_STEP, until - self.t_model)
            if self.wd_deadline < self._t0 + self.t_model + h:  # the watchdog fires inside this step
                h = max(self.wd_deadline - self._t0 - self.t_model, 0.0)
                if h > 0:
                    self.x = rk4_step(self._plant_time(), self.x, self._applied(), h, self.plant)
                self.t_model += h
                self._expire()
                continue
            self.x = rk4_step(self._plant_time(), self.x, self._applied(), h, self.plant)
            self.t_model += h

    def _now(self) -> float:
        """Bring the emulation up to the present; returns the time since open."""
        t = self._clock()  # one reading: a second one, after a thread switch, could lie past the deadline
        now = t - self._t0
        self._advance(now)
        if t > self.wd_deadline and not self.wd_expired:
            self._expire()
        return now

    def _expire(self) -> None:
        at = self.wd_deadline  # it expired at its deadline, on the board's clock, however late we got here
        self.wd_expired = True
        self._before_expiry = (self.analog_out.copy(), self.digital_out.copy())
        self.wd_deadline = math.inf
        if self.wd_analog is not None:
            self.analog_out[:] = self.wd_analog
        if self.wd_digital is not None:
            self.digital_out[:] = (self.wd_digital == 1).astype(np.int8)
        if self.wd_other is not None:
            self.led[:] = self.wd_other
        self._emit("watchdog_expired", board_s=at, reloaded_s=self.wd_reloaded)

    def _counts(self, pitch_yaw: list[int] | None = None) -> np.ndarray:
        """Encoders 0-3 (the motors' shafts are not modelled: 0); ``pitch_yaw``: the sensor's raw counts."""
        if pitch_yaw is None:
            pitch_yaw = [encoder_counts(float(self.x[i]), ENCODER_COUNTS[2 + i]) for i in range(2)]
        raw = np.array([0, 0, *self._wired(pitch_yaw)], dtype=np.int64)
        counts = (raw - self.offsets).astype(np.int32)
        if self._faulty("stuck_encoder"):
            if self._frozen is None:
                self._frozen = counts.copy()
            return self._frozen.copy()
        return counts

    def _wired(self, pitch_yaw):
        """The pitch and yaw encoders' counts (or rates) as channels 2 and 3 see them on this rig's wiring."""
        if self.wiring == "swapped_encoders":
            return [pitch_yaw[1], pitch_yaw[0]]
        if self.wiring == "inverted_yaw_encoder":
            return [pitch_yaw[0], -pitch_yaw[1]]
        return list(pitch_yaw)

    def _faulty(self, kind: str) -> bool:
        return (self.fault == kind and self.task is not None and self.task.running and self._armed_at is not None
                and self._clock() - self._armed_at >= self.fault_after)

    def _sample(self, analog_ch, encoder_ch, other_ch):
        pitch_yaw, tach_pitch_yaw = self._sensor.read(self.t_model, self.x)
        counts = self._counts(pitch_yaw)
        rates = [0.0, 0.0, *self._wired(tach_pitch_yaw)]  # counts/s
        tach = {ch: (0.0 if self._faulty("stuck_encoder") else rates[i]) for ch, i in _TACHO.items()}
        current = np.array(self._applied()) / _OHMS_EFFECTIVE
        a = np.array([current[int(c)] for c in analog_ch], dtype=np.float64)
        e = np.array([counts[int(c)] for c in encoder_ch], dtype=np.int32)
        o = np.array([tach.get(int(c), 0.0) for c in other_ch], dtype=np.float64)
        return a, e, o

    def _outputs_protected(self) -> None:
        if self.wd_expired:
            raise EmulatedHILError(EMULATOR_PROTECTED,
                                   "the watchdog has expired: outputs are protected until watchdog_clear()")

    # -- the HIL API --------------------------------------------------------------------------
    def open(self, card_type: str, card_identifier: str = "0") -> None:
        self._log("open", card_type=card_type, card_identifier=card_identifier)
        if card_type != BOARD_TYPE or card_identifier != "0":
            raise EmulatedHILError(-QERR_BOARD_NOT_FOUND,
                                   f"no {card_type} board {card_identifier!r} (the emulator has {BOARD_TYPE} '0')")
        if card_identifier in _OPEN_BOARDS:
            raise EmulatedHILError(-QERR_BOARD_ALREADY_OPEN, "the board is already open")
        _OPEN_BOARDS.add(card_identifier)
        self.identifier = card_identifier
        self._t0 = self._clock()
        if self.left_expired or card_identifier in _LEFT_EXPIRED:  # not power-cycled since it expired
            self.wd_expired = True
            self._before_expiry = (np.zeros(2), np.zeros(2, dtype=np.int8))
        self._emit("open")

    def close(self) -> None:
        self._log("close")
        with self._lock:
            if self.identifier is None:
                return
            if self._reading:
                self.violations.append("close while another thread is inside task_read")
            _OPEN_BOARDS.discard(self.identifier)
            if self.wd_expired:
                _LEFT_EXPIRED.add(self.identifier)
            else:
                _LEFT_EXPIRED.discard(self.identifier)
            self.identifier = None
            self.analog_out[:] = 0.0  # the amplifier is unpowered once the board is closed
            self.digital_out[:] = 0
            self._emit("close")
            if self._trace is not None:
                self._trace.close()
                self._trace = None

    def is_valid(self) -> bool:
        return self.identifier is not None

    def set_digital_directions(self, input_channels, num_input_channels, output_channels, num_output_channels):
        self._log("set_digital_directions", inputs=num_input_channels, outputs=output_channels.dtype.name,
                  n=num_output_channels)
        if input_channels is not None or num_input_channels:
            raise TypeError("the Aero 2 has no digital inputs: pass None, 0")
        _check("output channels", output_channels, np.uint32, num_output_channels)
        self._require_open("set_digital_directions")

    def set_encoder_counts(self, channels, num_channels, buffer) -> None:
        self._log("set_encoder_counts", channels=channels.dtype.name, buffer=buffer.dtype.name, n=num_channels)
        _check("channels", channels, np.uint32, num_channels)
        _check("counts buffer", buffer, np.int32, num_channels)
        with self._lock:
            self._require_open("set_encoder_counts")
            self._now()
            self._frozen = None
            raw = self._counts().astype(np.int64) + self.offsets
            for c, v in zip(channels[:num_channels], buffer[:num_channels]):
                self.offsets[int(c)] = raw[int(c)] - int(v)

    def _write(self, name: str, channels, num_channels, buffer, dtype, store) -> None:
        """An output write: dtype checks, the watchdog's protection, ``store(channel, value)``, a trace line."""
        self._log(name, channels=channels.dtype.name, buffer=buffer.dtype.name, n=num_channels,
                  values=buffer[:num_channels].tolist())
        _check("channels", channels, np.uint32, num_channels)
        _check(f"{name} buffer", buffer, dtype, num_channels)
        with self._lock:
            self._require_open(name)
            self._now()
            self._outputs_protected()
            for c, v in zip(channels[:num_channels], buffer[:num_channels]):
                store(int(c), v)
            self._emit(name)

    def write_analog(self, channels, num_channels, buffer) -> None:
        def store(c, v):
            self.analog_out[c] = float(v)

        self._write("write_analog", channels, num_channels, buffer, np.float64, store)

    def write_digital(self, channels, num_channels, buffer) -> None:
        def store(c, v):
            self.digital_out[c] = 1 if v else 0
            if self._t_run is None and v:
                self._t_run = self.t_model
                self._armed_at = self._clock()

        self._write("write_digital", channels, num_channels, buffer, np.int8, store)

    def write_other(self, channels, num_channels, buffer) -> None:
        def store(c, v):
            if c in _LEDS:
                self.led[_LEDS.index(c)] = float(v)

        self._write("write_other", channels, num_channels, buffer, np.float64, store)

    def task_create_reader(self, samples_in_buffer, analog_channels, num_analog, encoder_channels, num_encoder,
                           digital_channels, num_digital, other_channels, num_other):
        self._log("task_create_reader", samples_in_buffer=samples_in_buffer,
                  analog=analog_channels.dtype.name, encoder=encoder_channels.dtype.name,
                  digital=None if digital_channels is None else digital_channels.dtype.name,
                  other=other_channels.dtype.name)
        for name, arr, n in (("analog channels", analog_channels, num_analog),
                             ("encoder channels", encoder_channels, num_encoder),
                             ("other channels", other_channels, num_other)):
            _check(name, arr, np.uint32, n)
        if digital_channels is not None or num_digital:
            raise TypeError("the Aero 2 has no digital inputs: pass None, 0")
        self._require_open()
        self.task = _Task(int(samples_in_buffer), analog_channels[:num_analog].copy(),
                          encoder_channels[:num_encoder].copy(), None, other_channels[:num_other].copy())
        return self.task

    def task_set_buffer_overflow_mode(self, task, mode) -> None:
        self._log("task_set_buffer_overflow_mode", mode=int(mode))
        task.mode = int(mode)

    def task_start(self, task, clock, frequency, num_samples) -> None:
        self._log("task_start", clock=int(clock), frequency=float(frequency), num_samples=int(num_samples))
        if int(clock) != HARDWARE_CLOCK_0:
            raise EmulatedHILError(EMULATOR_NOT_OPEN, "the Aero 2 lists HARDWARE_CLOCK_0 only")
        with self._lock:
            self._require_open()
            task.period = 1.0 / float(frequency)
            task.next_due = self._clock()
            task.running = True
            task.buffer = deque(maxlen=task.samples_in_buffer)
            self._emit("task_start")

    def task_read(self, task, num_samples, analog_buffer, encoder_buffer, digital_buffer, other_buffer) -> int:
        with self._lock:
            if task is not self.task:
                self.violations.append("task_read on a deleted task")
                raise EmulatedHILError(EMULATOR_NOT_OPEN, "no such task")
            self._reading += 1
        try:
            return self._task_read(task, num_samples, analog_buffer, encoder_buffer, digital_buffer, other_buffer)
        finally:
            with self._lock:
                self._reading -= 1

    def _task_read(self, task, num_samples, analog_buffer, encoder_buffer, digital_buffer, other_buffer) -> int:
        _check("analog buffer", analog_buffer, np.float64, task.analog.size * num_samples)
        _check("encoder buffer", encoder_buffer, np.int32, task.encoder.size * num_samples)
        _check("other buffer", other_buffer, np.float64, task.other.size * num_samples)
        if digital_buffer is not None:
            raise TypeError("no digital channels in this task: pass None")
        read = 0
        while read < num_samples:
            if self._faulty("hung_board"):
                while self.identifier is not None and task.running:
                    time.sleep(0.01)  # hung: never returns a sample
                return read
            if self._faulty("failing_reads"):
                raise EmulatedHILError(EMULATOR_FAILED_READ, "emulated read failure")
            with self._lock:
                if not task.running or self.identifier is None:
                    return read
                if self.reads_blocked:
                    self._now()
                    if self.wd_expired:
                        raise EmulatedHILError(EMULATOR_PROTECTED, "the watchdog has expired: the card refuses "
                                                                   "access until watchdog_clear()")
                now = self._clock()
                while task.next_due <= now:  # produce every sample that has come due
                    self._advance(task.next_due - self._t0)
                    if len(task.buffer) == task.buffer.maxlen:
                        task.overflows += 1
                    task.buffer.append(self._sample(task.analog, task.encoder, task.other))
                    task.next_due += task.period
                if task.buffer:
                    a, e, o = task.buffer.popleft()
                    analog_buffer[read * a.size:(read + 1) * a.size] = a
                    encoder_buffer[read * e.size:(read + 1) * e.size] = e
                    other_buffer[read * o.size:(read + 1) * o.size] = o
                    read += 1
                    self.samples_read += 1
                    continue
                wait = task.next_due - now
            time.sleep(max(wait, 0.0))
        with self._lock:
            self._now()
        return read

    def task_get_buffer_overflows(self, task) -> int:
        return task.overflows

    def task_stop(self, task) -> None:
        self._log("task_stop")
        task.running = False

    def task_delete(self, task) -> None:
        self._log("task_delete")
        with self._lock:
            if self._reading:
                self.violations.append("task_delete while another thread is inside task_read")
            if self.task is task:
                self.task = None

    def watchdog_set_analog_expiration_state(self, channels, num_channels, voltages) -> None:
        self._log("watchdog_set_analog_expiration_state", channels=channels.dtype.name, buffer=voltages.dtype.name)
        self._watchdog_supported("watchdog_set_analog_expiration_state")
        _check("channels", channels, np.uint32, num_channels)
        _check("voltages", voltages, np.float64, num_channels)
        self.wd_analog = voltages[:num_channels].copy()

    def watchdog_set_digital_expiration_state(self, channels, num_channels, states) -> None:
        self._log("watchdog_set_digital_expiration_state", channels=channels.dtype.name, buffer=states.dtype.name)
        self._watchdog_supported("watchdog_set_digital_expiration_state")
        _check("channels", channels, np.uint32, num_channels)
        _check("digital states", states, np.int32, num_channels)
        if np.any(states[:num_channels] == 2):
            raise EmulatedHILError(-QERR_DIGITAL_EXPIRATION_STATE_TRISTATE_INVALID,
                                   "digital outputs may only be set high or low on watchdog expiration")
        self.wd_digital = states[:num_channels].copy()

    def watchdog_set_other_expiration_state(self, channels, num_channels, values) -> None:
        self._log("watchdog_set_other_expiration_state", channels=channels.dtype.name, buffer=values.dtype.name)
        self._watchdog_supported("watchdog_set_other_expiration_state")
        if self.led_expiry_refused:
            raise EmulatedHILError(_WATCHDOG_UNSUPPORTED, "other expiration states are not supported by this card")
        _check("channels", channels, np.uint32, num_channels)
        _check("other values", values, np.float64, num_channels)
        self.wd_other = values[:num_channels].copy()

    def watchdog_start(self, timeout: float) -> None:
        self._log("watchdog_start", timeout=float(timeout))
        self._watchdog_supported("watchdog_start")
        with self._lock:
            self._require_open()
            self.wd_timeout = float(timeout)
            self.wd_deadline = self._clock() + self.wd_timeout
            # what a killed driver leaves to the card: these states, wd_timeout after the last reload
            self._emit("watchdog_start", timeout_s=self.wd_timeout,
                       expiry_analog=None if self.wd_analog is None else self.wd_analog.tolist(),
                       expiry_digital=None if self.wd_digital is None else self.wd_digital.tolist())
        threading.Thread(target=self._watch, daemon=True).start()

    def _watch(self) -> None:
        """The board's own timer: expires the watchdog on time even while nobody calls the board."""
        while self.identifier is not None and self.wd_timeout > 0:
            wait = self.wd_deadline - self._clock()
            if wait <= 0:
                with self._lock:
                    if self.identifier is not None and not self.wd_expired and self._clock() > self.wd_deadline:
                        self._now()
                wait = 0.001
            time.sleep(min(max(wait, 0.0005), 0.005))

    def watchdog_reload(self) -> bool:
        self._watchdog_supported("watchdog_reload")
        with self._lock:
            self._now()
            if self.wd_expired:
                return False
            self.wd_reloaded = self._clock()
            self.wd_deadline = self.wd_reloaded + self.wd_timeout
            return True

    def watchdog_is_expired(self) -> bool:
        self._watchdog_supported("watchdog_is_expired")
        with self._lock:
            self._now()
            return self.wd_expired

    def watchdog_clear(self) -> None:
        """Lift the protection; with ``clear_restores`` the outputs go back to what they were before the expiry
        ("restores the hardware to its state prior to the watchdog timer expiring, if possible", hil.py)."""
        self._log("watchdog_clear")
        self._watchdog_supported("watchdog_clear")
        with self._lock:
            self._require_open("watchdog_clear")
            if self.wd_expired and self.clear_restores and self._before_expiry is not None:
                self.analog_out[:], self.digital_out[:] = self._before_expiry
                self._emit("watchdog_clear")
            self.wd_expired = False
            self._before_expiry = None

    def watchdog_stop(self) -> None:
        self._log("watchdog_stop")
        self._watchdog_supported("watchdog_stop")
        self.wd_deadline = math.inf
        self.wd_timeout = 0.0


def EmulatedAero2Board(identifier: str = "0", rate_hz: float = 500.0, watchdog_timeout: float = 0.1,
                       **emulation) -> Aero2Board:
    """The driver's board on this emulated card (heli_sim's model); ``emulation``: case, fault, trace, ..."""
    return Aero2Board(EmulatedHIL(**emulation), (EmulatedHILError,), identifier, rate_hz, watchdog_timeout)
