"""The driver's loop without ROS (heli_driver.loop.BoardLoop on the emulated board): what a node
wires to topics and services is plain callables here."""

from __future__ import annotations

import time

import numpy as np

from heli_driver.emulated_hil import EmulatedAero2Board
from heli_driver.loop import BoardLoop, LoopHooks
from heli_driver.safety import SafetyLimits


def _loop(answer, duration=0.2, **kw):
    board = EmulatedAero2Board()
    board.open()
    log, published = [], []
    holder = {}

    def publish(ns, position, velocity):
        published.append(ns)
        h = answer(ns, position)
        if h is not None:  # the answer arrives before the loop waits: this sample's command is fresh
            holder["loop"].command(h, ns, time.monotonic())

    hooks = LoopHooks(publish=publish, may_publish=lambda: True, log=lambda level, text: log.append((level, text)),
                      disarmed=lambda: log.append(("disarmed", "")), take_limits=lambda: None)
    loop = BoardLoop(board, SafetyLimits(), hooks, rate_hz=500.0, command_wait=0.0015, duration=duration, **kw)
    holder["loop"] = loop
    return loop, board, log, published


def test_armed_loop_publishes_applies_and_closes_the_board_at_the_end():
    loop, board, log, published = _loop(lambda ns, q: np.array([2.0, -1.0]))
    loop.request(lambda: loop.arm(True))
    loop.start()
    end = time.monotonic() + 30
    while not loop.finished and time.monotonic() < end:
        time.sleep(0.01)
    assert loop.finished and loop.exit_code == 0
    # duration 0.2 s of armed time at 500 Hz: exactly 100 samples, each answered before the loop waited
    # (fresh unless the loop thread itself woke later than command_wait after the sample: a loaded machine;
    # one more than a period late, it passes over the samples it missed for the newest)
    assert len(published) + loop.skipped == 100 and published[0] == 0
    assert set(published) <= {k * 2_000_000 for k in range(100)} and published == sorted(set(published))
    assert loop.fresh + loop.stale == 100
    d = loop.diagnostics()
    assert d["armed"] is True and d["trip"] == "-" and d["board"] == "closed" and d["steps"] == len(published)
    # the deadline budget, each from the sample; here the answer comes inside the publish call, so only
    # "written last" holds
    assert 0.0 < d["answered_ms_p50"] <= d["published_ms_p50"] <= d["written_ms_p50"]
    assert d["answered_ms_max"] >= d["answered_ms_p99"] >= d["answered_ms_p50"]
    assert ("info", "armed") in log and ("info", "finished 0.2 s of armed time") in log
    assert not board.is_open and board.card.analog_out.tolist() == [0.0, 0.0] and not board.amplifiers


def test_a_late_loop_takes_the_newest_sample_instead_of_answering_the_backlog():
    """A step that overruns by 40 ms (20 periods; the HIL watchdog's 100 ms not reached, with 60 ms to spare for a
    loaded machine's scheduling: at 60 ms a unit-tier run on two workers failed 1 in 10) costs those samples
    once: the next step takes the newest sample in the board's buffer.  Answering every buffered one instead
    (1 ms a step here), the loop stayed behind for ~60 steps, each stale."""
    overran = []

    def answer(ns, q):
        # the first step from the 101st sample on overruns (on a loaded machine the 101st itself may be passed
        # over for a newer one: a fresh-clone run had no overrun at all with ns == 100 T); every step costs 1 ms
        late = not overran and ns >= 100 * 2_000_000
        if late:
            overran.append(ns)
        time.sleep(0.04 if late else 0.001)
        return np.array([1.0, 0.0])

    loop, board, log, published = _loop(answer, duration=1.0)
    loop.request(lambda: loop.arm(True))
    loop.start()
    end = time.monotonic() + 30
    while not loop.finished and time.monotonic() < end:
        time.sleep(0.01)
    assert loop.finished and loop.exit_code == 0, log
    gaps = np.diff(published) // 2_000_000
    assert gaps.max() >= 18, gaps.max()  # the overrun's samples were passed over in one go
    # ~21 samples missed by the overrun (the board's clock went on), each counted stale; more on a loaded machine
    # (a 1 ms sleep can take 2): how many is not this test's point (answering the backlog, nothing was skipped)
    assert loop.skipped >= 18 and loop.fresh + loop.stale == 500 and loop.stale >= loop.skipped, (loop.fresh,
                                                                                                  loop.stale)


def test_disarmed_loop_publishes_nothing_and_stop_turns_everything_off():
    loop, board, log, published = _loop(lambda ns, q: np.array([5.0, 5.0]), duration=0.0)
    loop.start()
    time.sleep(0.2)
    loop.stop()
    assert published == [] and loop.finished and loop.exit_code == 0
    assert not board.is_open and not board.amplifiers and board.card.analog_out.tolist() == [0.0, 0.0]


def test_a_trip_disarms_through_the_hook_and_latches():
    """A pitch beyond the limit trips: 0 V, amplifiers off, the node told to clear ``armed``."""
    loop, board, log, _ = _loop(lambda ns, q: np.array([0.0, 0.0]), duration=0.0)
    loop.limits = SafetyLimits(pitch_limit=0.01)
    board.card.x[0] = 0.05  # the body held 0.05 rad up
    loop.request(lambda: loop.arm(True))
    loop.start()
    end = time.monotonic() + 10
    while not loop.safety.trip and time.monotonic() < end:
        time.sleep(0.01)
    time.sleep(0.05)
    loop.stop()
    assert "pitch" in loop.safety.trip and ("disarmed", "") in log
    assert loop.reset_refusal().startswith("cannot reset, still")


def test_a_trip_ends_a_run_with_a_duration_unless_told_to_wait():
    """With a duration a trip ends the loop (exit 3, board closed); end_on_trip=False keeps it running."""
    from heli_nodekit.exit_codes import Exit

    for end_on_trip in (True, False):
        loop, board, log, _ = _loop(lambda ns, q: np.array([0.0, 0.0]), duration=5.0, end_on_trip=end_on_trip)
        loop.limits = SafetyLimits(pitch_limit=0.01)
        board.card.x[0] = 0.05
        loop.request(lambda: loop.arm(True))
        loop.start()
        end = time.monotonic() + 10
        while not loop.safety.trip and time.monotonic() < end:
            time.sleep(0.01)
        time.sleep(0.2)
        if end_on_trip:
            assert loop.finished and loop.exit_code == Exit.TRIPPED and not board.is_open
            assert any(text.startswith("the run ends: tripped (pitch") for _lvl, text in log), log
        else:
            assert not loop.finished and board.is_open and not board.amplifiers
            loop.stop()


def _armed_loop(board, duration=5.0, written=lambda: None):
    """A loop on ``board`` (opened here) that answers every measurement with 0 V, armed at once."""
    board.open()
    log = []
    holder = {}

    def publish(ns, position, velocity):
        holder["loop"].command(np.zeros(2), ns, time.monotonic())

    hooks = LoopHooks(publish=publish, may_publish=lambda: True, log=lambda level, text: log.append((level, text)),
                      disarmed=lambda: None, take_limits=lambda: None, written=written)
    loop = holder["loop"] = BoardLoop(board, SafetyLimits(), hooks, rate_hz=500.0, command_wait=0.0015,
                                      duration=duration)
    loop.request(lambda: loop.arm(True))
    return loop, log


def _until(cond, timeout=20.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)
    return cond()


def test_a_read_refused_by_an_expired_watchdog_takes_the_trip_path_and_its_exit_code():
    """The card may refuse the read, not the write, once the watchdog expired ("prevents further access to the
    hardware"): the same trip as a refused write -- 0 V and the amplifiers LOW after the clear, latched, exit 3 --
    not the I/O-error exit (4)."""
    from heli_nodekit.exit_codes import Exit

    board = EmulatedAero2Board(reads_blocked=True)
    steps = []

    def written():  # the expiry lands right after a write: the next board call is the read
        steps.append(1)
        if len(steps) == 50:
            board.card.expire_now()

    loop, log = _armed_loop(board, written=written)
    loop.start()
    assert _until(lambda: loop.finished), log
    assert loop.exit_code == Exit.TRIPPED and "HIL watchdog expired" in loop.safety.trip, (loop.exit_code, log)
    assert "task_read refused" in loop.safety.trip
    assert board.card.analog_out.tolist() == [0.0, 0.0] and board.card.digital_out.tolist() == [0, 0]
    assert not board.is_open and board.card.violations == []


def test_stop_stops_the_task_and_joins_the_loop_before_the_task_is_deleted():
    """A loop blocked in a read (a hung board): stop() stops the task, the read returns, the loop's own thread
    closes the board -- no task_delete or close while another thread is inside task_read (the emulator counts)."""
    board = EmulatedAero2Board(fault="hung_board", fault_after=0.05)
    loop, log = _armed_loop(board, duration=0.0)
    loop.start()
    assert _until(lambda: board.card._reading and board.card._armed_at is not None
                  and time.monotonic() - board.card._armed_at > 0.3)
    loop.stop()
    assert loop.finished and loop.exit_code == 0, log
    assert board.card.violations == [] and not board.is_open
    assert board.card.analog_out.tolist() == [0.0, 0.0] and board.card.digital_out.tolist() == [0, 0]


def test_passing_over_samples_never_runs_past_the_armed_duration():
    """A step late by 60 ms (30 samples) within the last ten samples of a 0.2 s run: the loop passes over samples
    only up to the duration, so the run is exactly 100 samples (a fresh-clone run on a loaded machine counted
    steps + skipped = 6003 for a 12 s run: skips at the end were never checked against the duration).  The late
    step is the first answered from sample 90 on (from sample 97, a loaded fresh-clone run passed over 97-99 on
    its own and never made one)."""
    late = []

    def answer(ns, q):
        if not late and ns >= 90 * 2_000_000:
            late.append(ns)
            time.sleep(0.06)
        return np.zeros(2)

    loop, board, log, published = _loop(answer, duration=0.2)
    loop.request(lambda: loop.arm(True))
    loop.start()
    end = time.monotonic() + 30
    while not loop.finished and time.monotonic() < end:
        time.sleep(0.01)
    assert loop.finished and loop.exit_code == 0 and late
    assert len(published) + loop.skipped == 100, (len(published), loop.skipped)
    assert loop.skipped >= 1 and ("info", "finished 0.2 s of armed time") in log
