"""The driver's safety layer as pure functions of time and inputs (no ROS, no board).

Every control period the driver calls :func:`step` with the latest command, when it
arrived, and the board's sample; it returns the new :class:`SafetyState` and what to
apply (:class:`Output`).  Precedence, highest first:

1. **trip** (latched): |pitch| > ``pitch_limit``, |yaw| > ``yaw_limit``, |motor current| >
   ``current_limit``, or an encoder that does not move while more than ``stuck_volts`` are
   applied for ``stuck_time`` -> 0 V, amplifiers off, until :func:`reset`;
2. **disarmed** -> 0 V, amplifiers off (the state at start; :func:`arm` changes it);
3. **command watchdog**: a command is never applied beyond ``command_timeout`` after the
   sample it answers was taken (the driver passes that time as ``last_command``): when the
   output decided now would be held past that (the driver holds it for one period, ``hold``),
   the driver stops the body itself until fresh commands resume -- a *controlled stop* (IEC
   60204-1 stop category 1: power stays on to bring the motion to a stop, then it goes): for
   ``brake_time`` s after the last fresh command the rotors brake the body's motion
   (:func:`brake`: ``a = -brake_gain * v`` through the nominal ``B``, toward no pose), then 0 V
   (amplifiers stay enabled).  ``brake_time = 0`` is stop category 0: 0 V at once.  Why: 0 V
   lets the Aero 2 coast on its inertia, and from the tracked reference a 1 s coast leaves the
   pitch bound at about a third of the phases, a 3 s one at most (docs/aero2.md, "Stalls").  Unless
   ``command_loss_trip`` is set (> 0): a command stream that was established since arming and
   has then been silent for that long latches a trip (a lost link to a controller on another
   host must not hand the helicopter back to it by itself when the link returns);
4. **clamp**: the command limited to +/-``voltage_limit``; NaN/Inf -> 0 V and a fault.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from heli_sim.model import VOLTAGE_LIMIT, nominal_terms_scalar
from heli_sim.presets import plant_params, why_not

__all__ = ["SafetyLimits", "SafetyState", "Output", "clamp", "command_fresh", "trip_reason", "step", "arm",
           "reset", "latch", "overdue", "brake", "MAX_VOLTAGE", "MAX_COMMAND_TIMEOUT", "MAX_COMMAND_LOSS",
           "MAX_BRAKE_TIME"]

MAX_VOLTAGE = VOLTAGE_LIMIT  # the amplifiers' maximum
MAX_COMMAND_TIMEOUT = 0.05
MAX_COMMAND_LOSS = 5.0
MAX_BRAKE_TIME = 10.0


@dataclass(frozen=True)
class SafetyLimits:
    voltage_limit: float = 18.0  # the amplifier's recommended range
    command_timeout: float = 0.02
    pitch_limit: float = 0.5  # rad; the controller's constraint Kc is 0.368
    yaw_limit: float = 0.45  # rad; Kc 0.281
    current_limit: float = 1.8  # A; the amplifier's peak is 2 A
    stuck_volts: float = 4.0
    stuck_time: float = 0.5
    command_loss_trip: float = 0.0  # s without a fresh command (after fresh ones since arming): trip; 0: never
    brake_time: float = 5.0  # s of controlled stop after the last fresh command, then 0 V (0: 0 V at once)
    brake_gain: float = 10.0  # 1/s: the braking deceleration per rad/s of motion
    brake_deadband: float = 0.02  # rad/s of motion the brake leaves alone (a tachometer's offset brakes nothing)
    brake_model: str = "aero2"  # the preset whose nominal B turns the deceleration into volts

    def validate(self) -> "SafetyLimits":
        if not 0.0 < self.voltage_limit <= MAX_VOLTAGE:
            raise ValueError(f"voltage_limit must be in (0, {MAX_VOLTAGE:g}] V, got {self.voltage_limit}")
        if not 0.0 < self.command_timeout <= MAX_COMMAND_TIMEOUT:
            raise ValueError(f"command_timeout must be in (0, {MAX_COMMAND_TIMEOUT:g}] s, got {self.command_timeout}")
        for name in ("pitch_limit", "yaw_limit", "current_limit", "stuck_volts", "stuck_time"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.command_loss_trip != 0.0 and not self.command_timeout < self.command_loss_trip <= MAX_COMMAND_LOSS:
            raise ValueError(f"command_loss_trip must be 0 (never) or in (command_timeout {self.command_timeout:g}, "
                             f"{MAX_COMMAND_LOSS:g}] s, got {self.command_loss_trip}")
        if not 0.0 <= self.brake_time <= MAX_BRAKE_TIME:
            raise ValueError(f"brake_time must be in [0, {MAX_BRAKE_TIME:g}] s, got {self.brake_time}")
        if not (self.brake_gain > 0.0 and self.brake_deadband >= 0.0):
            raise ValueError(f"brake_gain must be > 0 and brake_deadband >= 0, got {self.brake_gain}, "
                             f"{self.brake_deadband}")
        why = why_not(self.brake_model)
        if why:
            raise ValueError(f"brake_model: {why}")
        return self


@dataclass(frozen=True)
class SafetyState:
    armed: bool = False
    trip: str = ""  # the latched trip reason ("" = none)
    fresh: bool = False  # commands were fresh at the last step
    holding_events: int = 0  # command-watchdog expiries (fresh -> not fresh while armed)
    streaming: bool = False  # fresh commands arrived since arming (what command_loss_trip watches)
    braking: bool = False  # the command watchdog's controlled stop is on
    faults: int = 0  # non-finite commands replaced by 0 V
    still_since: float | None = None  # since when the encoders have not moved under load
    last_counts: tuple | None = None


@dataclass(frozen=True)
class Output:
    volts: np.ndarray
    amplifiers: bool
    led: str  # a key of heli_driver.board.LED
    event: str = ""  # a transition worth logging


def clamp(command, limit: float) -> tuple[np.ndarray, bool]:
    """``(volts, fault)``: the command limited to +/-``limit``; any NaN/Inf gives 0 V and ``fault``."""
    v = np.asarray(command, dtype=float)
    if not np.all(np.isfinite(v)):
        return np.zeros(2), True
    return np.clip(v, -limit, limit), False


def command_fresh(now: float, last_command: float | None, timeout: float, hold: float = 0.0) -> bool:
    """The last command, applied now and held for ``hold`` s, stays within ``timeout`` s of ``last_command``
    (the time of the sample it answers)."""
    return last_command is not None and now + hold - last_command <= timeout


def overdue(now: float, last: float | None, timeout: float) -> bool:
    """The loop has not completed an iteration for ``timeout`` s (a hung board)."""
    return last is not None and now - last > timeout


def brake(position, velocity, limits: SafetyLimits) -> np.ndarray:
    """The controlled stop's volts: the deceleration ``-brake_gain * v`` (each rate less its deadband, so
    ``|v| <= brake_deadband`` brakes nothing) through the nominal ``B`` of ``brake_model``, scaled within
    ``voltage_limit``.  It only takes motion out (no pose is its target); non-finite inputs give 0 V."""
    th, v0, v1 = float(position[0]), float(velocity[0]), float(velocity[1])
    if not (math.isfinite(th) and math.isfinite(v0) and math.isfinite(v1)):
        return np.zeros(2)
    g, db = limits.brake_gain, limits.brake_deadband
    a0 = -g * math.copysign(max(abs(v0) - db, 0.0), v0)
    a1 = -g * math.copysign(max(abs(v1) - db, 0.0), v1)
    _l0, _l1, b00, b01, b10, b11 = nominal_terms_scalar(th, v0, v1, plant_params(limits.brake_model))
    det = b00 * b11 - b01 * b10
    u = np.array(((b11 * a0 - b01 * a1) / det, (-b10 * a0 + b00 * a1) / det))
    peak = float(np.max(np.abs(u)))
    return u * (limits.voltage_limit / peak) if peak > limits.voltage_limit else u


def trip_reason(position, current, limits: SafetyLimits) -> str:
    """Why the outputs must be latched off now ("" if they need not)."""
    pitch, yaw = float(position[0]), float(position[1])
    if not (math.isfinite(pitch) and math.isfinite(yaw)):
        return "non-finite position"
    if abs(pitch) > limits.pitch_limit:
        return f"pitch {pitch:+.3f} rad beyond +/-{limits.pitch_limit:g}"
    if abs(yaw) > limits.yaw_limit:
        return f"yaw {yaw:+.3f} rad beyond +/-{limits.yaw_limit:g}"
    i = np.abs(np.asarray(current, dtype=float))
    if np.any(~np.isfinite(i)) or np.any(i > limits.current_limit):
        return f"motor current {np.asarray(current).tolist()} A beyond {limits.current_limit:g} A"
    return ""


def _stuck(state: SafetyState, now: float, counts, applied: np.ndarray, limits: SafetyLimits):
    """(still_since, reason): encoders frozen while more than stuck_volts are applied."""
    counts = tuple(int(c) for c in counts)
    loaded = bool(np.any(np.abs(applied) > limits.stuck_volts))
    if not loaded or counts != state.last_counts:
        return None, counts, ""
    since = state.still_since if state.still_since is not None else now
    if now - since >= limits.stuck_time:
        return since, counts, f"encoders {list(counts)} frozen for {now - since:.2f} s under {applied.tolist()} V"
    return since, counts, ""


def step(state: SafetyState, now: float, command, last_command: float | None, position, current, counts,
         applied, limits: SafetyLimits, hold: float = 0.0, source: str = "",
         velocity=None) -> tuple[SafetyState, Output]:
    """One period of the safety layer; ``applied`` is what the previous step put out (V), ``hold`` how
    long the output decided now stays on (the driver's period), ``source`` where the commands come from
    (words for a command-loss trip, e.g. that the quantizer runs on another host), ``velocity`` the
    measured rates (rad/s) the controlled stop brakes (None: no brake, 0 V at once)."""
    off = np.zeros(2)
    still, last_counts, stuck = _stuck(state, now, counts, np.asarray(applied, dtype=float), limits)
    state = replace(state, still_since=still, last_counts=last_counts)
    if not state.trip:
        reason = trip_reason(position, current, limits) or stuck
        if reason:
            state = replace(state, trip=reason, armed=False, fresh=False, streaming=False)
            return state, Output(off, False, "tripped", f"tripped: {reason}")
    if state.trip:
        return state, Output(off, False, "tripped")
    if not state.armed:
        return replace(state, fresh=False), Output(off, False, "standby")
    if not command_fresh(now, last_command, limits.command_timeout, hold):
        if state.streaming and limits.command_loss_trip > 0.0 and now - last_command > limits.command_loss_trip:
            reason = f"commands lost: none for {(now - last_command) * 1e3:.0f} ms{source}"
            return (replace(state, trip=reason, armed=False, fresh=False, streaming=False),
                    Output(off, False, "tripped", f"tripped: {reason}"))
        braking = (state.streaming and last_command is not None and velocity is not None and limits.brake_time > 0.0
                   and now - last_command <= limits.command_timeout + limits.brake_time)
        if state.fresh:
            event = ("command watchdog: no fresh command, braking the motion (then 0 V after "
                     f"{limits.brake_time:g} s)" if braking else "command watchdog: no fresh command, holding 0 V")
        elif state.braking and not braking:
            event = f"command watchdog: braked {limits.brake_time:g} s, holding 0 V"
        else:
            event = ""
        volts = brake(position, velocity, limits) if braking else off
        return (replace(state, fresh=False, braking=braking,
                        holding_events=state.holding_events + (1 if state.fresh else 0)),
                Output(volts, True, "holding", event))
    volts, fault = clamp(command, limits.voltage_limit)
    event = "commands resumed" if not state.fresh else ""
    if fault:
        return (replace(state, fresh=True, streaming=True, braking=False, faults=state.faults + 1),
                Output(off, True, "holding", "non-finite command: 0 V"))
    return replace(state, fresh=True, streaming=True, braking=False), Output(volts, True, "armed", event)


def latch(state: SafetyState, reason: str) -> SafetyState:
    """Latch a trip found outside :func:`step` (e.g. the board's watchdog expired)."""
    return replace(state, trip=state.trip or reason, armed=False, fresh=False, streaming=False)


def arm(state: SafetyState, on: bool) -> tuple[SafetyState, str]:
    """``(state, refusal)``: arming is refused while a trip is latched."""
    if on and state.trip:
        return state, f"tripped ({state.trip}): call the reset service first"
    if on == state.armed:
        return state, ""  # already so: a repeated request changes nothing
    return replace(state, armed=on, fresh=False, streaming=False, braking=False), ""


def reset(state: SafetyState, position, current, limits: SafetyLimits) -> tuple[SafetyState, str]:
    """Clear a latched trip once its cause is gone; the driver stays disarmed (arm again to continue)."""
    if not state.trip:
        return state, ""
    reason = trip_reason(position, current, limits)
    if reason:
        return state, f"cannot reset, still {reason}"
    return replace(state, trip="", armed=False, fresh=False, streaming=False, still_since=None), ""
