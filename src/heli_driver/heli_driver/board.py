"""The Aero 2 board: ``open / read / write / close`` over a Quanser HIL card, real or emulated.

The same code drives both cards (ros2_control's split: the emulated board is the
plant's mock behind the same interface).  Facts (Quanser Aero 2 user manual, Quanser HIL API documentation):

- board type ``quanser_aero2_usb``, identifier ``"0"`` (the first board);
- encoder 2 = pitch (2880 counts/rev), 3 = yaw (4096 counts/rev), zeroed at open
  (all four counters, as Quanser's ``Aero2`` class does): **start with the body level**;
- tachometers (other 14002 / 14003) in counts/s; motor currents on analog in 0 / 1;
- analog out 0 = front (pitch) rotor, 1 = rear (yaw) rotor, volts; digital out 0 / 1 =
  amplifier enables (int8); LEDs = other out 11000-11002 (float64 0..1);
- a task reader on HARDWARE_CLOCK_0 with a 1 s buffer, OVERWRITE_ON_OVERFLOW: ``read()``
  blocks until the board's next sample, so the board paces the loop;
- the HIL watchdog: expiration states 0 V, amplifiers LOW (int32 DigitalState), LED blue at
  open; ``watchdog_start`` when the amplifiers are first enabled; every ``write`` reloads it.  If the board refuses
  the motors' or the amplifiers' expiration state, ``hardware_watchdog`` is False and the driver runs its own
  (software) dead-man check; a refused LED state is only noted (``notes``).

The sequences, each written once here, follow Quanser's own (``../shared/aero2-facts.md``, "Corrections"):

- start-up (:meth:`open`), as the HIL Initialize code QUARC generates for ``quanser_aero2_usb``: ``open``, then
  ``watchdog_clear`` (a board left expired by a killed run refuses its outputs until cleared; -599 "not supported"
  ignored), then ``set_digital_directions`` for DO 0/1, then the initial outputs (0 V, amplifiers LOW);
- expiry: the card "prevents further access to the hardware" -- whichever call fails first (a read or a write),
  :meth:`_guarded` turns it into :class:`WatchdogExpired`, and the loop's one trip path follows;
- recovery (:meth:`recover_watchdog`): ``watchdog_clear`` "restores the hardware to its state prior to the
  watchdog timer expiring, if possible" (hil.py), so 0 V and the amplifiers LOW are written right after it;
- shutdown: :meth:`stop_task` from any thread (a blocked ``task_read`` returns), the reading thread joined, then
  :meth:`close` on that thread: 0 V, amplifiers off, LED red, task delete, close -- each step attempted even if an
  earlier one failed (thread-safety of one card across threads is not documented: one thread at a time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Aero2Board", "BoardError", "WatchdogExpired", "Sample", "QuanserAero2Board", "LED", "DifferenceVelocity",
           "SampleClock"]

from .hil_facts import (ALL_ENCODERS, AMPLIFIERS, BOARD_TYPE, CURRENTS, DIGITAL_LOW, ENCODER_COUNTS, ENCODERS,
                        HARDWARE_CLOCK_0, INFINITE, LEDS, MOTORS, OVERWRITE_ON_OVERFLOW, QERR_HIL_WATCHDOG_CLEAR,
                        QERR_HIL_WATCHDOG_STOP, TACHOMETERS, hil_error_code)

#: LED colours (R, G, B); see docs/aero2.md, "Running on the Aero 2".
LED = {"standby": (1.0, 1.0, 0.0), "armed": (0.0, 1.0, 0.0), "holding": (1.0, 0.4, 0.0),
       "tripped": (1.0, 0.0, 1.0), "stopped": (1.0, 0.0, 0.0), "watchdog": (0.0, 0.0, 1.0)}

_INSTALL_HINT = (
    "the Quanser HIL Python API (quanser.hardware) is not installed. It is not on PyPI: on Ubuntu 24.04 "
    "configure Quanser's apt repository (wget https://repo.quanser.com/debian/release/config/configure_repo.sh; "
    "run it) and `sudo apt-get install quanser-sdk python3-quanser-apis`; on Windows install QUARC or the Quanser "
    "SDK and `pip install` the quanser_api wheels from %QUARC_DIR%\\python (QUARC) or %QSDK_DIR%python (the "
    "Quanser SDK alone). See docs/aero2.md. "
    "Without hardware use the emulated board (scripts/heli run hardware --emulated).")


class BoardError(RuntimeError):
    """A board call failed (its HIL error code and text are in the message) or the board is unusable."""


class WatchdogExpired(BoardError):
    """The HIL watchdog expired (the loop did not write in time): the board put its outputs off."""


@dataclass
class Sample:
    position: np.ndarray  # pitch, yaw, rad (since zeroing)
    velocity: np.ndarray  # pitch, yaw, rad/s (tachometers)
    current: np.ndarray  # motor 0, motor 1, A
    counts: np.ndarray  # pitch, yaw encoder counts


class SampleClock:
    """When the board took sample ``k``: ``t_k = origin + k T``.  ``origin`` is the earliest
    ``returned_at - k T`` seen (the read that waited least), allowed to creep forward by ``creep``
    per sample so a board clock slower than this computer's (up to 100 ppm) is followed.

    ``lag`` (how long after its sample a read returned) tells a loop that has fallen behind: it must
    then not wait for anything, or the board's buffer keeps it behind (measured: waiting 1.5 ms for a
    command in a 2 ms period, the loop drifted up to 155 periods behind and the helicopter diverged).
    """

    def __init__(self, period: float, creep: float = 1e-4):
        self.period = period
        self.creep = creep * period
        self.origin: float | None = None

    def update(self, k: int, returned_at: float) -> tuple[float, float]:
        """``(t_k, lag)`` for the ``k``-th sample read, returned at ``returned_at``."""
        candidate = returned_at - k * self.period
        self.origin = candidate if self.origin is None else min(self.origin + self.creep, candidate)
        t_k = self.origin + k * self.period
        return t_k, returned_at - t_k


class DifferenceVelocity:
    """Velocity from encoder differences through a first-order low-pass (time constant ``tau``):
    ``v_k = v_{k-1} + a ((q_k - q_{k-1}) / dt - v_{k-1})``, ``a = dt / (tau + dt)``."""

    def __init__(self, tau: float = 0.01):
        self.tau = tau
        self._q = None
        self.v = np.zeros(2)

    def __call__(self, q: np.ndarray, dt: float) -> np.ndarray:
        if self._q is not None and dt > 0:
            a = dt / (self.tau + dt)
            self.v = self.v + a * ((q - self._q) / dt - self.v)
        self._q = q.copy()
        return self.v


class Aero2Board:
    """One Aero 2 on a HIL ``card`` (``quanser.hardware.HIL`` or heli_driver.emulated_hil.EmulatedHIL).

    ``errors``: the card's exception types (HILError), turned into :class:`BoardError`."""

    def __init__(self, card, errors: tuple, identifier: str = "0", rate_hz: float = 500.0,
                 watchdog_timeout: float = 0.1):
        self.card = card
        self.errors = errors
        self.identifier = identifier
        self.rate_hz = rate_hz
        self.watchdog_timeout = watchdog_timeout
        self.hardware_watchdog = False
        self.watchdog_running = False
        self.watchdog_problem = ""
        self.notes: list[str] = []  # what open() found that is not a failure (a refused LED expiration state)
        self.is_open = False
        self.amplifiers = False
        self.task = None
        self._a = np.zeros(2, dtype=np.float64)
        self._e = np.zeros(2, dtype=np.int32)
        self._o = np.zeros(2, dtype=np.float64)
        self._v = np.zeros(2, dtype=np.float64)
        self._rad = np.array([2 * math.pi / ENCODER_COUNTS[int(c)] for c in ENCODERS])

    def _call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except self.errors as e:
            code = getattr(e, "error_code", "?")
            text = e.get_error_message() if hasattr(e, "get_error_message") else str(e)
            raise BoardError(f"{what} failed: HIL error {code}: {text}") from e

    def _guarded(self, what: str, fn, *args):
        """A read or a write, either of which an expired watchdog may refuse (the card "prevents further access
        to the hardware"): a refusal while the watchdog has expired is :class:`WatchdogExpired`, whichever call
        it was, so the loop takes one trip path."""
        try:
            return self._call(what, fn, *args)
        except BoardError:
            expired = False
            if self.watchdog_running:
                try:
                    expired = bool(self.card.watchdog_is_expired())
                except self.errors:
                    pass
            if expired:
                raise WatchdogExpired(f"the HIL watchdog had expired ({what} refused): the board put 0 V out and "
                                      f"the amplifiers off") from None
            raise

    def _watchdog_call(self, what: str, fn, unsupported: int) -> None:
        """A watchdog call whose "not supported" error (``unsupported``) Quanser's own sequence ignores."""
        try:
            fn()
        except self.errors as e:
            if hil_error_code(e) != unsupported:
                raise BoardError(f"{what} failed: HIL error {getattr(e, 'error_code', '?')}") from e

    # -- open / read / write / close ------------------------------------------------------------
    def open(self) -> None:
        """Open the board, zero the encoders, outputs off, set the watchdog's expiration states, create the
        sampling task.  :meth:`start` then starts the task and the watchdog (from the loop that will feed it)."""
        c = self.card
        self._call(f"open({BOARD_TYPE!r}, {self.identifier!r})", c.open, BOARD_TYPE, self.identifier)
        self.is_open = True
        # QUARC's HIL Initialize: clear a watchdog a killed run left expired (its outputs are protected until
        # then), ignoring "not supported"; then the amplifier enables as outputs, then the initial outputs
        self._watchdog_call("watchdog_clear (at open)", c.watchdog_clear, QERR_HIL_WATCHDOG_CLEAR)
        self._call("set_digital_directions", c.set_digital_directions, None, 0, AMPLIFIERS, 2)
        self.zero_encoders()
        self._call("write_analog (0 V)", c.write_analog, MOTORS, 2, np.zeros(2, dtype=np.float64))
        self.enable(False)
        self.set_led(LED["standby"])
        # each expiration state on its own: the motors' and the amplifiers' are the watchdog, the LED's is a nicety
        # (Quanser's wrapper says no card supports it; QUARC's Aero 2 defaults set it)
        refused = []
        for what, call, channels, n, values in (
                ("motors 0 V", c.watchdog_set_analog_expiration_state, MOTORS, 2, np.zeros(2, dtype=np.float64)),
                ("amplifiers LOW", c.watchdog_set_digital_expiration_state, AMPLIFIERS, 2,
                 np.full(2, DIGITAL_LOW, dtype=np.int32)),
                ("LED blue", c.watchdog_set_other_expiration_state, LEDS, 3,
                 np.array(LED["watchdog"], dtype=np.float64))):
            try:
                call(channels, n, values)
            except self.errors as e:
                refused.append((what, getattr(e, "error_code", "?")))
        essential = [(w, code) for w, code in refused if w != "LED blue"]
        if essential:
            self.watchdog_problem = "HIL watchdog refused (" + ", ".join(f"{w}: error {code}" for w, code in
                                                                       essential) + ")"
        else:
            self.hardware_watchdog = True
        if any(w == "LED blue" for w, _ in refused):
            self.notes.append("the board refused the LED's watchdog expiration state: an expiry leaves the LED as "
                              "it was (the motors' 0 V and the amplifiers' LOW are set)")
        n = int(self.rate_hz)  # one second of samples, as Quanser's Aero2 class
        self.task = self._call("task_create_reader", c.task_create_reader, n, CURRENTS, 2, ENCODERS, 2, None, 0,
                               TACHOMETERS, 2)
        self._call("task_set_buffer_overflow_mode", c.task_set_buffer_overflow_mode, self.task,
                   OVERWRITE_ON_OVERFLOW)

    def start(self) -> None:
        """Start sampling on the board's clock: :meth:`read` now returns one sample per period."""
        self._call("task_start", self.card.task_start, self.task, HARDWARE_CLOCK_0, float(self.rate_hz), INFINITE)

    def start_watchdog(self) -> None:
        """Start the HIL watchdog (when the amplifiers are enabled): from now on every period must write."""
        if not self.hardware_watchdog or self.watchdog_running:
            return
        try:
            self.card.watchdog_start(float(self.watchdog_timeout))
            self.watchdog_running = True
        except self.errors as e:
            self.hardware_watchdog = False
            self.watchdog_problem = f"HIL watchdog refused (error {getattr(e, 'error_code', '?')})"

    def recover_watchdog(self) -> None:
        """After an expiry: stop and clear the watchdog to regain the outputs, then write 0 V and the amplifiers
        LOW -- the clear "restores the hardware to its state prior to the watchdog timer expiring, if possible"
        (hil.py), which may be the amplifiers on.  :meth:`start_watchdog` starts it again at the next arming."""
        self._watchdog_call("watchdog_stop", self.card.watchdog_stop, QERR_HIL_WATCHDOG_STOP)
        self._call("watchdog_clear", self.card.watchdog_clear)
        self.watchdog_running = False
        self._call("write_analog (0 V after the clear)", self.card.write_analog, MOTORS, 2,
                   np.zeros(2, dtype=np.float64))
        self._call("write_digital (amplifiers LOW after the clear)", self.card.write_digital, AMPLIFIERS, 2,
                   np.zeros(2, dtype=np.int8))
        self.amplifiers = False

    def read(self) -> Sample:
        """The next sample; blocks until the board's clock produces it."""
        n = self._guarded("task_read", self.card.task_read, self.task, 1, self._a, self._e, None, self._o)
        if n < 1:
            raise BoardError("task_read returned no sample (the task stopped)")
        counts = self._e.astype(np.int64)
        return Sample(counts * self._rad, self._o * self._rad, self._a.copy(), counts)

    def write(self, volts) -> None:
        """Motor voltages [front/pitch, rear/yaw]; reloads the watchdog (:class:`WatchdogExpired` once it
        expired — the write itself is then refused by the board, which raises first)."""
        self._v[0], self._v[1] = volts[0], volts[1]
        self._guarded("write_analog", self.card.write_analog, MOTORS, 2, self._v)
        if self.watchdog_running and not self._call("watchdog_reload", self.card.watchdog_reload):
            raise WatchdogExpired("the HIL watchdog had expired: the board put 0 V out and the amplifiers off")

    def enable(self, on: bool) -> None:
        """Amplifiers on or off (digital out 0/1)."""
        self._guarded("write_digital", self.card.write_digital, AMPLIFIERS, 2,
                     np.full(2, 1 if on else 0, dtype=np.int8))
        self.amplifiers = on

    def set_led(self, rgb) -> None:
        self._guarded("write_other (LED)", self.card.write_other, LEDS, 3, np.asarray(rgb, dtype=np.float64))

    def zero_encoders(self) -> None:
        """The current attitude becomes pitch = yaw = 0."""
        self._call("set_encoder_counts", self.card.set_encoder_counts, ALL_ENCODERS, 4, np.zeros(4, dtype=np.int32))

    def watchdog_expired(self) -> bool:
        return self.watchdog_running and bool(self._call("watchdog_is_expired", self.card.watchdog_is_expired))

    def stop_task(self) -> None:
        """Stop the sampling task (any thread): a ``task_read`` blocked in the loop returns; the loop's thread
        then closes the board.  Errors are left to :meth:`close`, which stops it again."""
        if self.task is not None:
            try:
                self.card.task_stop(self.task)
            except self.errors:
                pass

    def _clear_if_expired(self) -> None:
        if self.card.watchdog_is_expired():
            self.card.watchdog_clear()

    def overflows(self) -> int:
        return int(self._call("task_get_buffer_overflows", self.card.task_get_buffer_overflows, self.task))

    def close(self) -> list[str]:
        """0 V, amplifiers off, LED red, stop and delete the task, close.  Every step is tried; returns
        the failures (empty when all went well)."""
        if not self.is_open:
            return []
        c = self.card
        failed = []
        steps = []
        if self.watchdog_running:  # stop it, and regain the outputs if it expired (they are protected then)
            steps += [("watchdog_stop", c.watchdog_stop), ("watchdog_clear", self._clear_if_expired)]
        steps += [
            ("write_analog (0 V)", lambda: c.write_analog(MOTORS, 2, np.zeros(2, dtype=np.float64))),
            ("write_digital (amplifiers off)", lambda: c.write_digital(AMPLIFIERS, 2, np.zeros(2, dtype=np.int8))),
            ("write_other (LED red)", lambda: c.write_other(LEDS, 3, np.array(LED["stopped"], dtype=np.float64))),
        ]
        if self.task is not None:
            steps += [("task_stop", lambda: c.task_stop(self.task)), ("task_delete", lambda: c.task_delete(self.task))]
        steps.append(("close", c.close))
        for what, fn in steps:
            try:
                fn()
            except self.errors as e:
                failed.append(f"{what}: HIL error {getattr(e, 'error_code', '?')}")
        self.amplifiers = False
        self.is_open = False
        self.task = None
        return failed


def QuanserAero2Board(identifier: str = "0", rate_hz: float = 500.0, watchdog_timeout: float = 0.1) -> Aero2Board:
    """The real board through Quanser's HIL API, imported only now (BoardError with install steps if missing)."""
    try:
        from quanser.hardware import HIL, HILError
    except ImportError as e:
        raise BoardError(_INSTALL_HINT) from e
    return Aero2Board(HIL(), (HILError,), identifier, rate_hz, watchdog_timeout)
