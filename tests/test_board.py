"""The Aero 2 board over the emulated HIL card: the calls the driver makes (checked against
Quanser's documented HIL API), the emulator's dtype checks, watchdog and faults."""

import math
import sys
import time

import numpy as np
import pytest

from heli_driver.board import Aero2Board, BoardError, QuanserAero2Board, WatchdogExpired
from heli_driver.emulated_hil import EmulatedAero2Board, EmulatedHIL, EmulatedHILError
from heli_driver.hil_facts import ALL_ENCODERS

pytestmark = pytest.mark.usefixtures("fresh_emulated_boards")


def _board(**kw) -> Aero2Board:
    return Aero2Board(EmulatedHIL(record_calls=True, **kw), (EmulatedHILError,))


def _names(board):
    return [name for name, _ in board.card.calls]


def test_open_enable_start_stop_disable_close_order_channels_and_dtypes():
    b = _board()
    b.open()
    b.start()
    for _ in range(3):
        b.read()
        b.write([0.0, 0.0])
    b.write(np.zeros(2))
    b.start_watchdog()
    b.enable(True)
    b.write([2.0, -1.0])
    assert b.close() == []
    calls = b.card.calls
    names = _names(b)
    # open first, with the documented board type and identifier
    assert calls[0] == ("open", {"card_type": "quanser_aero2_usb", "card_identifier": "0"})
    # zeroing: all four encoder counters, uint32 channels, int32 counts, before the task starts
    zi = names.index("set_encoder_counts")
    assert calls[zi][1] == {"channels": "uint32", "buffer": "int32", "n": 4} and zi < names.index("task_start")
    # outputs off at open: 0 V (float64), amplifiers low (int8), LED standby (float64)
    first_analog = next(a for n, a in calls if n == "write_analog")
    first_digital = next(a for n, a in calls if n == "write_digital")
    assert first_analog["buffer"] == "float64" and first_analog["values"] == [0.0, 0.0]
    assert first_digital["buffer"] == "int8" and first_digital["values"] == [0, 0]
    # watchdog: expiration states (digital as int32 DigitalState LOW, LED blue) before watchdog_start
    wd = {n: a for n, a in calls if n.startswith("watchdog_set")}
    assert wd["watchdog_set_digital_expiration_state"]["buffer"] == "int32"
    assert wd["watchdog_set_analog_expiration_state"]["buffer"] == "float64"
    assert max(names.index(n) for n in wd) < names.index("watchdog_start")
    assert b.card.wd_other.tolist() == [0.0, 0.0, 1.0] and b.card.wd_digital.tolist() == [0, 0]
    # the task: currents AI 0/1, encoders 2/3, tachometers 14002/14003 on HARDWARE_CLOCK_0 at 500 Hz
    ti = names.index("task_create_reader")
    assert calls[ti][1] == {"samples_in_buffer": 500, "analog": "uint32", "encoder": "uint32", "digital": None,
                            "other": "uint32"}
    assert b.card.task is None  # deleted at close
    assert calls[names.index("task_start")][1] == {"clock": 0, "frequency": 500.0, "num_samples": 0x7FFFFFFF}
    assert calls[names.index("task_set_buffer_overflow_mode")][1] == {"mode": 1}  # OVERWRITE_ON_OVERFLOW
    # the amplifiers are enabled only on request, with 0 V written first, and the watchdog starts then
    enable = [i for i, (n, a) in enumerate(calls) if n == "write_digital" and a["values"] == [1, 1]]
    assert len(enable) == 1 and names.index("watchdog_start") < enable[0]
    assert calls[enable[0] - 2][0] == "write_analog" and calls[enable[0] - 2][1]["values"] == [0.0, 0.0]
    # close: 0 V, amplifiers off, LED red, task stop, task delete, close — in that order, last
    tail = [(n, a.get("values")) for n, a in calls[-7:]]
    assert tail == [("watchdog_stop", None), ("write_analog", [0.0, 0.0]), ("write_digital", [0, 0]),
                    ("write_other", [1.0, 0.0, 0.0]), ("task_stop", None), ("task_delete", None), ("close", None)]


def test_emulator_refuses_wrong_dtypes_loudly():
    card = EmulatedHIL()
    card.open("quanser_aero2_usb", "0")
    try:
        ch = np.array([0, 1], dtype=np.uint32)
        with pytest.raises(TypeError, match="int8"):
            card.write_digital(ch, 2, np.array([1.0, 1.0]))
        with pytest.raises(TypeError, match="uint32"):
            card.write_analog(np.array([0, 1]), 2, np.zeros(2))
        with pytest.raises(TypeError, match="int32"):
            card.set_encoder_counts(ALL_ENCODERS, 4, np.zeros(4))  # PAL's float64 zeros
        with pytest.raises(TypeError, match="int32"):
            card.watchdog_set_digital_expiration_state(ch, 2, np.zeros(2, dtype=np.int8))
    finally:
        card.close()


def test_encoders_count_in_quadrature_and_read_as_radians():
    b = _board()
    b.open()
    b.start()
    q = [2 * math.pi / 2880, 2 * math.pi / 4096]
    # at rest in the middle of a count: the model (no voltage) drifts half a count in ~0.26 s (pitch stiffness),
    # so a read that comes late on a loaded machine still sees these counts
    b.card.x[:] = [45.5 * q[0], -130.5 * q[1], 0.0, 0.0]
    s = b.read()
    b.close()
    assert s.counts.tolist() == [45, -131]
    np.testing.assert_allclose(s.position, [45 * q[0], -131 * q[1]])
    b = _board()  # a fresh task: its first sample comes after the state below
    b.open()
    b.start()
    b.card.x[:] = [0.1, -0.2, 0.5, -0.25]  # moving
    for _ in range(50):  # 0.1 s: the tachometers have timed the edges (heli_sim.sensor)
        s = b.read()
    true = b.card.x[2:].copy()
    b.close()
    np.testing.assert_allclose(s.velocity, true, atol=0.05)  # tachometer counts/s -> rad/s, an edge period late


def test_board_paces_the_loop():
    b = _board()
    b.open()
    b.start()
    t0 = time.monotonic()
    for _ in range(100):
        b.read()
        b.write([0.0, 0.0])
    elapsed = time.monotonic() - t0
    b.close()
    assert elapsed > 0.18  # 100 samples at 500 Hz: never faster than the board's clock (load can only slow it)


def _armed(**kw) -> Aero2Board:
    """An open board, sampling, amplifiers on at 5 V with the HIL watchdog running."""
    b = _board(**kw)
    b.open()
    b.start()
    b.write(np.zeros(2))
    b.start_watchdog()
    b.enable(True)
    b.write([5.0, 5.0])
    return b


def test_hil_watchdog_expiry_turns_outputs_off_and_protects_them():
    b = _armed()
    assert b.card.analog_out.tolist() == [5.0, 5.0]
    time.sleep(0.15)  # no reload for longer than the 0.1 s timeout
    assert b.card.wd_expired
    assert b.card.analog_out.tolist() == [0.0, 0.0] and b.card.digital_out.tolist() == [0, 0]
    assert b.card.led.tolist() == [0.0, 0.0, 1.0]  # blue
    with pytest.raises(WatchdogExpired):
        b.write([1.0, 1.0])
    b.recover_watchdog()
    b.write([0.0, 0.0])  # outputs usable again after the clear
    assert b.close() == []


def test_open_failure_is_a_clear_board_error():
    b = Aero2Board(EmulatedHIL(), (EmulatedHILError,), identifier="3")
    with pytest.raises(BoardError, match=r"open\('quanser_aero2_usb', '3'\) failed: HIL error -108"):
        b.open()


def test_real_board_without_the_sdk_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "quanser", None)
    monkeypatch.setitem(sys.modules, "quanser.hardware", None)
    with pytest.raises(BoardError, match="quanser-sdk python3-quanser-apis"):
        QuanserAero2Board()


def test_faults_count_from_arming_failing_reads_and_stuck_encoder():
    b = EmulatedAero2Board(fault="failing_reads", fault_after=0.05)
    b.open()
    b.start()
    for _ in range(50):  # 0.1 s of samples, never armed: no fault yet
        b.read()
    b.enable(True)
    with pytest.raises(BoardError, match="task_read failed"):
        for _ in range(100):
            b.read()
    assert b.close() == []
    b = EmulatedAero2Board(fault="stuck_encoder", fault_after=0.0)
    b.open()
    b.start()
    b.enable(True)
    first = b.read().counts.tolist()
    b.card.x[:2] = [0.2, 0.2]
    s = b.read()
    assert s.counts.tolist() == first and s.velocity.tolist() == [0.0, 0.0]
    b.close()


def test_sample_clock_finds_the_board_time_and_a_loop_that_fell_behind():
    from heli_driver.board import SampleClock

    c = SampleClock(0.002)
    t0 = 100.0
    returns = [t0 + k * 0.002 + (0.0003 if k % 3 else 0.00005) for k in range(50)]  # reads wake 50-300 us late
    lags = [c.update(k, r)[1] for k, r in enumerate(returns)]
    assert max(lags[10:]) < 0.0004
    t_k, lag = c.update(50, t0 + 50 * 0.002 + 0.007)  # this read came 3.5 periods late: behind
    assert lag > 0.002 and abs(t_k - (t0 + 0.1 + 0.00005)) < 1e-4
    slow = SampleClock(0.002)  # a board clock 50 ppm slower than ours is followed, not taken for lag
    lags = [slow.update(k, k * 0.002 * (1 + 50e-6))[1] for k in range(200_000)]
    assert max(lags) < 1e-5


# -- Quanser's sequences (../shared/aero2-facts.md, "Corrections"), each against the emulator's faithful branch --
def test_open_clears_a_watchdog_a_killed_run_left_expired_then_sets_the_digital_directions():
    """A board left expired (a killed run; the card not power-cycled) refuses its outputs until cleared: open
    clears it first, as QUARC's HIL Initialize does, then makes DO 0/1 outputs, then writes 0 V."""
    b = _armed()
    b.card.expire_now()
    b.card.close()  # the process dies here: no clear, no stop
    again = _board()
    again.open()
    names = _names(again)
    assert names[:3] == ["open", "watchdog_clear", "set_digital_directions"]
    assert names.index("set_digital_directions") < names.index("write_analog")
    again.start()
    again.write([1.0, 1.0])  # the outputs are usable
    assert again.close() == []
    previous = _board(left_expired=True)  # the same, left by another process
    previous.open()
    previous.write([0.0, 0.0])
    assert previous.close() == []


def test_a_card_without_watchdog_clear_still_opens_and_one_without_a_watchdog_falls_back_to_software():
    b = _board(watchdog="no_clear")  # -599 at open: ignored, as QUARC does
    b.open()
    assert b.hardware_watchdog and b.close() == []
    b = _board(watchdog="none")
    b.open()
    assert not b.hardware_watchdog and "HIL watchdog refused (motors 0 V: error -595" in b.watchdog_problem
    b.start()
    b.write(np.zeros(2))
    b.start_watchdog()  # nothing to start
    b.enable(True)
    b.write([1.0, 1.0])
    assert b.close() == [] and b.card.digital_out.tolist() == [0, 0]


def test_recovery_writes_0_V_and_the_amplifiers_low_after_the_clear():
    """The clear "restores the hardware to its state prior to the watchdog timer expiring" (hil.py): 5 V and the
    amplifiers on, here.  Recovery must write 0 V and LOW right after it, read back from the card's outputs."""
    b = _armed()
    b.card.expire_now()
    assert b.card.digital_out.tolist() == [0, 0]  # the expiration state
    with pytest.raises(WatchdogExpired, match="write_analog refused"):
        b.write([5.0, 5.0])
    b.recover_watchdog()
    assert b.card.digital_out.tolist() == [0, 0] and b.card.analog_out.tolist() == [0.0, 0.0]
    names = _names(b)
    clear = len(names) - 1 - names[::-1].index("watchdog_clear")
    assert [(n, a.get("values")) for n, a in b.card.calls[clear + 1:clear + 3]] == [("write_analog", [0.0, 0.0]),
                                                                                  ("write_digital", [0, 0])]
    assert not b.amplifiers and b.close() == []
    nothing = _armed(clear_restores=False)  # the emulator's other branch: a clear that restores nothing
    nothing.card.expire_now()
    nothing.card.watchdog_clear()
    assert nothing.card.digital_out.tolist() == [0, 0]
    nothing.close()


def test_a_refused_led_expiration_state_keeps_the_watchdog_on_the_motors_and_amplifiers():
    b = _armed(led_expiry_refused=True)
    assert b.hardware_watchdog and b.watchdog_running and b.watchdog_problem == ""
    assert any("LED" in n for n in b.notes)
    b.card.expire_now()
    assert b.card.analog_out.tolist() == [0.0, 0.0] and b.card.digital_out.tolist() == [0, 0]
    b.recover_watchdog()
    assert b.close() == []


def test_a_read_refused_after_an_expiry_is_a_watchdog_expiry_not_an_io_error():
    b = _armed(reads_blocked=True)
    b.read()
    b.card.expire_now()
    with pytest.raises(WatchdogExpired, match="task_read refused"):
        b.read()
    b.recover_watchdog()
    b.read()  # access regained
    assert b.close() == []


def test_the_emulator_uses_quanser_s_error_codes():
    from heli_driver import emulated_hil
    from heli_driver.hil_facts import QERR_BOARD_ALREADY_OPEN, QERR_BOARD_NOT_FOUND, hil_error_code

    assert not hasattr(emulated_hil, "QERR_HIL_WATCHDOG_EXPIRED") and not hasattr(emulated_hil, "QERR_NOT_OPEN")
    card = EmulatedHIL()
    with pytest.raises(EmulatedHILError) as e:
        card.open("quanser_aero2_usb", "1")
    assert hil_error_code(e.value) == QERR_BOARD_NOT_FOUND == 108
    card.open("quanser_aero2_usb", "0")
    with pytest.raises(EmulatedHILError) as e:
        EmulatedHIL().open("quanser_aero2_usb", "0")
    assert hil_error_code(e.value) == QERR_BOARD_ALREADY_OPEN == 1073
    card.close()
    with pytest.raises(EmulatedHILError) as e:
        EmulatedHIL(watchdog="none").watchdog_stop()
    assert hil_error_code(e.value) == 596  # QERR_HIL_WATCHDOG_STOP: "stop not supported"
