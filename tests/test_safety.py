"""The driver's safety layer (heli_driver.safety): pure functions of time and inputs."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from heli_driver import safety
from heli_driver.safety import SafetyLimits, SafetyState

LIM = SafetyLimits()
ZERO = np.zeros(2)


def _step(state, now, cmd, last, pos=(0.0, 0.0), cur=(0.0, 0.0), counts=(0, 0), applied=(0.0, 0.0), lim=LIM):
    return safety.step(state, now, np.asarray(cmd, float), last, np.asarray(pos), np.asarray(cur), counts,
                       np.asarray(applied), lim)


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=2, max_size=2),
       st.floats(min_value=0.1, max_value=24.0))
def test_clamp_never_exceeds_the_limit_and_zeroes_non_finite(cmd, limit):
    out, fault = safety.clamp(cmd, limit)
    assert np.all(np.abs(out) <= limit)
    if all(math.isfinite(c) for c in cmd):
        assert not fault and np.allclose(out, np.clip(cmd, -limit, limit))
    else:
        assert fault and np.all(out == 0.0)


@pytest.mark.parametrize("field, value, reason", [
    ("voltage_limit", 24.5, "voltage_limit must be in (0, 24] V"),
    ("voltage_limit", 0.0, "voltage_limit must be in (0, 24] V"),
    ("command_timeout", 0.06, "command_timeout must be in (0, 0.05] s"),
    ("pitch_limit", -1.0, "pitch_limit must be > 0"),
    ("command_loss_trip", 0.01, "command_loss_trip must be 0 (never) or in (command_timeout 0.02, 5] s"),
    ("command_loss_trip", 6.0, "command_loss_trip must be 0 (never) or in (command_timeout 0.02, 5] s"),
])
def test_limits_refused_with_reason(field, value, reason):
    with pytest.raises(ValueError, match=reason.replace("(", r"\(").replace("]", r"\]").replace(")", r"\)")):
        SafetyLimits(**{field: value}).validate()


def test_disarmed_is_zero_volts_amplifiers_off():
    s, out = _step(SafetyState(), 1.0, [5.0, 5.0], 1.0)
    assert not out.amplifiers and np.all(out.volts == 0) and out.led == "standby"


def test_armed_fresh_command_is_clamped_to_the_limit():
    s, _ = safety.arm(SafetyState(), True)
    s, out = _step(s, 1.0, [30.0, -5.0], 0.999)
    assert out.amplifiers and out.led == "armed"
    np.testing.assert_array_equal(out.volts, [18.0, -5.0])


def test_nan_command_gives_zero_volts_and_a_fault():
    s, _ = safety.arm(SafetyState(), True)
    s, out = _step(s, 1.0, [math.nan, 1.0], 0.999)
    assert np.all(out.volts == 0) and s.faults == 1 and out.amplifiers


def test_command_watchdog_holds_zero_until_fresh_commands_resume():
    """A command is never applied beyond command_timeout (20 ms) after it arrived, given that the output
    decided now is held for one period (2 ms)."""
    s, _ = safety.arm(SafetyState(), True)
    s, out = _step(s, 1.000, [6.0, 6.0], 0.999)
    assert out.volts[0] == 6.0
    s, out = safety.step(s, 1.017, np.full(2, 6.0), 0.999, ZERO, ZERO, (0, 0), ZERO, LIM, hold=0.002)
    assert out.volts[0] == 6.0  # applied until 1.019: 20 ms after it arrived
    s, out = safety.step(s, 1.0185, np.full(2, 6.0), 0.999, ZERO, ZERO, (0, 0), ZERO, LIM, hold=0.002)
    assert np.all(out.volts == 0) and s.holding_events == 1  # it would be held until 1.0205: 0 V now
    s, out = _step(s, 1.0215, [6.0, 6.0], 0.999)  # 22.5 ms: hold 0 V, amplifiers stay on
    assert np.all(out.volts == 0) and out.amplifiers and out.led == "holding" and s.holding_events == 1
    s, out = _step(s, 1.030, [6.0, 6.0], 0.999)
    assert np.all(out.volts == 0) and s.holding_events == 1  # one expiry, not one per step
    s, out = _step(s, 1.032, [4.0, 4.0], 1.031)  # a fresh command: resume
    assert out.volts[0] == 4.0 and "resumed" in out.event


def test_a_lost_command_stream_latches_a_trip_after_command_loss_trip_naming_its_source():
    """command_loss_trip 0.2 s: the watchdog's 0 V first (at 20 ms), then, 200 ms after the last command's
    sample, a latched trip naming where the commands came from; commands that come back change nothing."""
    lim = SafetyLimits(command_loss_trip=0.2)
    where = " from heli_quantizer, on the other host"
    s, _ = safety.arm(SafetyState(), True)
    s, out = safety.step(s, 1.000, np.full(2, 6.0), 0.999, ZERO, ZERO, (0, 0), ZERO, lim, 0.002, where)
    assert out.volts[0] == 6.0 and s.streaming
    s, out = safety.step(s, 1.030, np.full(2, 6.0), 0.999, ZERO, ZERO, (0, 0), ZERO, lim, 0.002, where)
    assert out.led == "holding" and out.amplifiers and np.all(out.volts == 0)  # the watchdog: 0 V, not a trip
    s, out = safety.step(s, 1.1985, np.full(2, 6.0), 0.999, ZERO, ZERO, (0, 0), ZERO, lim, 0.002, where)
    assert out.led == "holding" and not s.trip  # 199.5 ms since the sample: not yet
    s, out = safety.step(s, 1.201, np.full(2, 6.0), 0.999, ZERO, ZERO, (0, 0), ZERO, lim, 0.002, where)
    assert out.led == "tripped" and not out.amplifiers and not s.armed
    assert s.trip == "commands lost: none for 202 ms from heli_quantizer, on the other host", s.trip
    s, out = safety.step(s, 1.300, np.full(2, 6.0), 1.299, ZERO, ZERO, (0, 0), ZERO, lim, 0.002, where)
    assert out.led == "tripped" and np.all(out.volts == 0) and not out.amplifiers  # the link is back: still off
    assert "reset" in safety.arm(s, True)[1]


def test_command_loss_trip_waits_for_a_stream_and_is_off_by_default():
    """Armed with no command yet (the controller starting), nothing trips; 0 (the default) never trips."""
    s, _ = safety.arm(SafetyState(), True)
    s, out = _step(s, 5.0, [6.0, 6.0], None, lim=SafetyLimits(command_loss_trip=0.2))
    assert out.led == "holding" and not s.trip
    s, _ = _step(s, 5.002, [6.0, 6.0], 5.001)
    s, out = _step(s, 9.0, [6.0, 6.0], 5.001)  # 4 s without a command, command_loss_trip 0: hold 0 V
    assert out.led == "holding" and out.amplifiers and not s.trip
    s, _ = safety.arm(s, False)
    s, _ = safety.arm(s, True)  # a stream is one since this arming: the old command does not count
    s, out = _step(s, 9.5, [6.0, 6.0], 5.001, lim=SafetyLimits(command_loss_trip=0.2))
    assert out.led == "holding" and not s.trip


@pytest.mark.parametrize("pos, cur, why", [
    ((0.51, 0.0), (0.0, 0.0), "pitch"),
    ((0.0, -0.46), (0.0, 0.0), "yaw"),
    ((0.0, 0.0), (0.1, -1.9), "motor current"),
])
def test_trip_latches_until_reset_and_rearm(pos, cur, why):
    s, _ = safety.arm(SafetyState(), True)
    s, out = _step(s, 1.0, [5.0, 5.0], 0.999, pos=pos, cur=cur)
    assert why in s.trip and not out.amplifiers and np.all(out.volts == 0) and out.led == "tripped"
    s, out = _step(s, 1.002, [5.0, 5.0], 1.001)  # cause gone: still latched
    assert s.trip and not out.amplifiers and np.all(out.volts == 0)
    s2, refusal = safety.arm(s, True)
    assert "reset" in refusal and not s2.armed
    _, refusal = safety.reset(s, np.asarray(pos), np.asarray(cur), LIM)
    assert "cannot reset" in refusal
    s, refusal = safety.reset(s, ZERO, ZERO, LIM)
    assert not refusal and not s.trip and not s.armed  # reset leaves it disarmed
    s, out = _step(s, 1.004, [5.0, 5.0], 1.003)
    assert not out.amplifiers
    s, refusal = safety.arm(s, True)
    s, out = _step(s, 1.006, [5.0, 5.0], 1.005)
    assert not refusal and out.amplifiers and out.volts[0] == 5.0


def test_frozen_encoders_under_load_trip():
    s, _ = safety.arm(SafetyState(), True)
    t = 1.0
    for _ in range(300):  # 0.6 s at 500 Hz with 6 V applied and the counts never changing
        s, out = _step(s, t, [6.0, 6.0], t - 0.001, counts=(12, 7), applied=(6.0, 6.0))
        t += 0.002
    assert "frozen" in s.trip and not out.amplifiers


def test_moving_encoders_or_low_voltage_do_not_trip():
    s, _ = safety.arm(SafetyState(), True)
    t = 1.0
    for k in range(300):
        s, out = _step(s, t, [6.0, 6.0], t - 0.001, counts=(k, 7), applied=(6.0, 6.0))
        s, out = _step(s, t, [1.0, 1.0], t - 0.001, counts=(5, 5), applied=(1.0, 1.0))
        t += 0.002
    assert not s.trip


def test_latch_from_outside():
    s, _ = safety.arm(SafetyState(), True)
    s = safety.latch(s, "HIL watchdog expired")
    assert s.trip == "HIL watchdog expired" and not s.armed


def test_arming_an_armed_driver_changes_nothing():
    """A repeated arm request (a client asking again after a lost reply) keeps the state as it is."""
    from heli_driver import safety

    s, refusal = safety.arm(SafetyState(), True)
    assert not refusal and s.armed
    s = dataclasses.replace(s, fresh=True)
    again, refusal = safety.arm(s, True)
    assert not refusal and again == s


def _b(lim=LIM, theta=0.0):
    from heli_sim.model import nominal_terms
    from heli_sim.presets import plant_params

    return nominal_terms(np.array([theta, 0.0, 0.0, 0.0]), plant_params(lim.brake_model))[1]


def test_the_brake_decelerates_each_axis_by_gain_times_its_motion_beyond_the_deadband():
    v = np.array([0.04, -0.03])
    u = safety.brake((0.1, 0.0), v, LIM)
    assert np.max(np.abs(u)) < LIM.voltage_limit  # (the Aero 2's rotors: about 0.02 rad/s^2 per volt)
    accel = _b() @ u  # what the nominal rotors do with these volts
    assert np.allclose(accel, -LIM.brake_gain * (np.abs(v) - LIM.brake_deadband) * np.sign(v))
    assert np.all(safety.brake((0.0, 0.0), (0.015, -0.02), LIM) == 0.0)  # within the deadband: nothing
    assert np.all(safety.brake((0.0, 0.0), (math.nan, 0.3), LIM) == 0.0)  # a broken rate brakes nothing
    fast = safety.brake((0.0, 0.0), (3.0, 2.0), LIM)  # more than the limit allows: scaled, direction kept
    assert math.isclose(float(np.max(np.abs(fast))), LIM.voltage_limit)
    slow = safety.brake((0.0, 0.0), (3.0, 2.0), dataclasses.replace(LIM, voltage_limit=1e6))
    assert np.allclose(fast / np.linalg.norm(fast), slow / np.linalg.norm(slow))


@given(st.tuples(st.floats(-0.6, 0.6), st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
       st.floats(min_value=0.5, max_value=24.0))
def test_the_brake_only_takes_motion_out_and_stays_within_the_limit(state, limit):
    """The nominal rotors' power on the body under the brake, v . (B u), is never positive: it drives the
    body toward no pose, it only slows it."""
    theta, v0, v1 = state
    lim = dataclasses.replace(LIM, voltage_limit=limit)
    u = safety.brake((theta, 0.0), (v0, v1), lim)
    assert np.all(np.abs(u) <= limit * (1 + 1e-12))
    assert float(np.dot((v0, v1), _b(lim, theta) @ u)) <= 1e-12


def test_the_command_watchdog_brakes_for_brake_time_then_holds_0_V():
    """Commands stop: the controlled stop (the brake's volts against the measured motion) from
    command_timeout on, 0 V once brake_time has passed since the last command's sample, the
    command again once fresh ones come."""
    lim = dataclasses.replace(LIM, brake_time=1.0)
    v, pos = np.array([0.2, -0.1]), np.array([0.1, 0.0])

    def at(s, now, last, vel=v):
        return safety.step(s, now, np.full(2, 6.0), last, pos, ZERO, (0, 0), ZERO, lim, 0.002, velocity=vel)

    s, _ = safety.arm(SafetyState(), True)
    s, out = at(s, 1.000, 0.999)
    assert out.volts[0] == 6.0
    s, out = at(s, 1.030, 0.999)
    assert out.led == "holding" and out.amplifiers and s.braking and "braking" in out.event
    assert np.allclose(out.volts, safety.brake(pos, v, lim))
    s, out = at(s, 2.017, 0.999)  # 1.018 s after the sample: still braking
    assert s.braking and not out.event and np.any(out.volts != 0)
    s, out = at(s, 2.021, 0.999)  # past command_timeout + brake_time: 0 V
    assert not s.braking and np.all(out.volts == 0) and "holding 0 V" in out.event and out.amplifiers
    s, out = at(s, 2.5, 0.999)
    assert np.all(out.volts == 0) and not out.event and s.holding_events == 1
    s, out = at(s, 2.6, 2.599)
    assert out.volts[0] == 6.0 and "resumed" in out.event and not s.braking


@pytest.mark.parametrize("case", ["brake_time 0", "no rate", "never streamed"])
def test_the_command_watchdog_holds_0_V_at_once_without_a_controlled_stop(case):
    """brake_time 0 (stop category 0), no measured rate, or no command since arming: 0 V, no brake."""
    lim = dataclasses.replace(LIM, brake_time=0.0) if case == "brake_time 0" else LIM
    vel = None if case == "no rate" else np.array([0.3, 0.3])
    s, _ = safety.arm(SafetyState(), True)
    if case != "never streamed":
        s, _ = safety.step(s, 1.0, np.full(2, 6.0), 0.999, ZERO, ZERO, (0, 0), ZERO, lim, 0.002, velocity=vel)
    s, out = safety.step(s, 1.05, np.full(2, 6.0), 0.999 if case != "never streamed" else None, ZERO, ZERO, (0, 0),
                         ZERO, lim, 0.002, velocity=vel)
    assert out.led == "holding" and np.all(out.volts == 0) and not s.braking


def test_brake_limits_are_checked():
    for bad in (dict(brake_time=-1.0), dict(brake_time=11.0), dict(brake_gain=0.0), dict(brake_deadband=-0.1),
                dict(brake_model="nope")):
        with pytest.raises(ValueError, match="brake"):
            SafetyLimits(**bad).validate()
