"""After a stall (issue 35): the reference's way back (heli_control.reference.Rejoin), the lateness of a
backlog (heli_msgs_py.stamps.Lateness), and the controller node's resume and open-loop hold, in this process on
an intra-process bus (as composed), message by message."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from hypothesis import given
from hypothesis import strategies as st

from heli_control.reference import Rejoin, SineReference
from heli_msgs_py.interface import COMMAND, QUANTIZED, TOPICS, fill_joint_state, make_joint_state
from heli_msgs_py.stamps import Lateness
from heli_nodekit.intra import IntraProcessBus

T = 2_000_000  # ns: 500 Hz
REF = SineReference()


def _numeric(f, t, h=1e-6):
    return (f(t + h) - f(t - h)) / (2 * h)


@given(st.floats(0.0, 30.0), st.floats(0.0, 30.0), st.floats(0.1, 5.0),
       st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)), st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
       st.floats(0.01, 0.99))
def test_the_rejoin_starts_at_the_bodys_state_and_ends_on_the_paused_trajectory(start, tau0, duration, offset,
                                                                                velocity, s):
    j = Rejoin(start, tau0, offset, duration, velocity)
    first = j(start, REF)
    assert np.allclose(first.xd, REF(tau0).xd + np.asarray(offset)) and np.allclose(first.xd_dot, velocity)
    t = start + s * duration
    here = j(t, REF)  # its derivatives are those of its position (what the controller's alpha_1 uses)
    assert np.allclose(_numeric(lambda x: j(x, REF).xd, t), here.xd_dot, atol=1e-5)
    assert np.allclose(_numeric(lambda x: j(x, REF).xd_dot, t, 1e-7), here.xd_ddot, atol=1e-4)
    end = start + duration
    assert j.done(end) and math.isclose(j.tau(end), end - j.lag, abs_tol=1e-9)
    assert math.isclose(j.lag, start - tau0 + duration / 2)
    near_end = j(end - 1e-9, REF)  # the body's state has faded out: the trajectory, without a jump
    assert np.allclose(near_end.xd, REF(end - 1e-9 - j.lag).xd, atol=1e-7)
    assert np.allclose(near_end.xd_dot, REF(end - 1e-9 - j.lag).xd_dot, atol=1e-6)
    later = j(end + 1.0, REF)  # then the trajectory itself, lag s behind the stamps' clock
    assert np.allclose(later.xd, REF(end + 1.0 - j.lag).xd)


def test_the_rejoins_acceleration_stays_near_the_trajectorys_own():
    """Paused and resumed, the reference asks at most about the trajectory's own acceleration of the rig
    (a rig with weak rotors cannot chase a trajectory that ran on during the stall)."""
    own = max(REF.amplitude) * REF.frequency ** 2
    for tau0 in np.linspace(0.0, 2 * math.pi, 40):
        j = Rejoin(10.0, tau0, (0.0, 0.0), 2.0)
        peak = max(float(np.max(np.abs(j(t, REF).xd_ddot))) for t in np.linspace(10.0, 12.0, 201))
        assert peak <= 1.35 * own, (tau0, peak, own)


def test_a_zero_ramp_pauses_the_reference_and_goes_on_at_once():
    j = Rejoin(5.0, 3.0, (0.05, 0.0), 0.0)
    assert j.done(5.0) and j.lag == 2.0 and np.allclose(j(5.0, REF).xd, REF(3.0).xd)


def test_lateness_is_the_delay_beyond_the_streams_best_and_forgets_a_slow_clock():
    late = Lateness(drift=1e-3)
    assert late(0.0, 100.0) == 0.0
    assert math.isclose(late(0.002, 100.0025), 0.0005, abs_tol=1e-5)  # 0.5 ms later than the first
    assert math.isclose(late(0.004, 101.004), 1.0, rel_tol=2e-3)  # a backlog: 1 s late
    slow = Lateness(drift=1e-3)  # a board clock 500 ppm slower than the host's: never late by itself
    assert max(slow(k * 0.002, k * 0.002 * (1 + 5e-4)) for k in range(0, 500_000, 50)) < 1e-3


def test_a_stray_stamp_cannot_make_the_stream_late_and_a_restart_starts_over():
    late = Lateness()
    stream = [late(k * 0.002, 10.0 + k * 0.002) for k in range(100)]
    assert max(stream) < 1e-9
    assert late(3600.0, 10.2) == 0.0  # a typo'd ros2 topic pub an hour ahead: not late, and it moves nothing
    assert late(0.202, 10.202) < 1e-9  # the genuine stream goes on, not late
    assert late(0.0, 11.0) == 0.0  # stamps back at 0: a restarted stream starts over
    assert late(0.002, 11.002) < 1e-9
    new = [late(100.0 + k * 0.002, 11.004 + k * 0.002) for k in range(3)]  # a new stream far ahead, confirmed
    assert new == [0.0, 0.0, 0.0] and late(100.006, 11.010) < 1e-9


@pytest.fixture
def controller():
    from heli_control.controller_node import ControllerNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    bus = IntraProcessBus()
    node = ControllerNode(bus=bus, context=ctx)
    seen = {"cmd": [], "ref": []}
    bus.subscribe(TOPICS["voltage_command"], lambda m: seen["cmd"].append(COMMAND.read(m)))
    bus.subscribe(TOPICS["reference"], lambda m: seen["ref"].append((list(m.position), list(m.velocity))))
    try:
        yield node, bus, seen
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _near(k, err=0.002):
    """A body near the reference at step ``k`` (so the command is not saturated and the networks learn)."""
    r = REF(k * T * 1e-9)
    return (float(r.xd[0]) + err, float(r.xd[1]) - err), (float(r.xd_dot[0]), float(r.xd_dot[1]))


def _step(node, bus, ns, pos, answer=True, vel=(0.0, 0.0)):
    """One measurement at ``ns`` (the body at ``pos``, ``vel``); with ``answer`` the quantizer's answer too."""
    node._on_joint_state(fill_joint_state(make_joint_state(), ns, pos, vel))
    bus.drain()
    if answer:
        node._on_quantized(QUANTIZED.fill(QUANTIZED.make(), (0.0, 0.0), ns))


def test_a_gap_in_the_measurements_resumes_from_the_pose_keeping_what_was_learned(controller):
    node, bus, seen = controller
    for k in range(300):  # learning while it tracks: the actor's weights move
        _step(node, bus, k * T, *_near(k)[:1], vel=_near(k)[1])
    weights = node.ctrl.Wa.copy()
    assert np.linalg.norm(weights) > 0
    paused = node._ref_t
    time.sleep(0.5)  # the stall: the stamps go on with the wall clock (the gate believes such a gap)
    k = 300 + 250
    _step(node, bus, k * T, (0.12, -0.02))
    assert node.resumes == 1 and node.restarts == 0
    assert np.array_equal(node.ctrl.Wa, weights)  # nothing learned across the gap, nothing forgotten
    pos, vel = seen["ref"][-1]
    assert np.allclose(pos, (0.12, -0.02)) and np.allclose(vel, 0.0)  # from rest where the body is
    assert math.isclose(node._ref_t, paused)  # the reference paused where the loop broke
    _step(node, bus, (k + 1) * T, (0.1201, -0.0201))
    assert not np.array_equal(node.ctrl.Wa, weights)  # learning again from the next step


def test_a_silent_quantizer_opens_the_loop_holds_the_pose_then_resumes(controller):
    """No quantized answer for max_step_gap (0.1 s) of measurements: every step holds the measured pose from
    rest and learns nothing; once answers come back the reference resumes from where it paused."""
    node, bus, seen = controller
    for k in range(200):
        _step(node, bus, k * T, *_near(k)[:1], vel=_near(k)[1])
    paused_at, weights = node._ref_t, None
    for k in range(200, 400):  # the quantizer stalled: measurements keep coming, answers do not
        _step(node, bus, k * T, (0.05 + 1e-4 * (k - 200), -0.03), answer=False)
        if k == 252:  # past max_step_gap (51 steps) without an answer: open
            assert node.open_steps > 0
            weights = node.ctrl.Wa.copy()
    assert weights is not None and np.array_equal(node.ctrl.Wa, weights)  # nothing learned while open
    pos, vel = seen["ref"][-1]
    assert np.allclose(pos, (0.05 + 1e-4 * 199, -0.03)) and np.allclose(vel, 0.0)  # holding the pose
    assert node.resumes == 1 and math.isclose(node._ref_t, paused_at, abs_tol=0.11)  # one stall, the reference waited
    for k in range(400, 410):  # answers again
        _step(node, bus, k * T, (0.0699 + 1e-4 * (k - 400), -0.03))
    assert node.open_steps == 401 - 250 and not np.array_equal(node.ctrl.Wa, weights)
    assert node._ref_t > paused_at  # moving on from where it paused


def test_an_answer_ahead_of_the_measurements_closes_nothing(controller):
    """A stray quantized message (a typo'd ros2 topic pub) cannot make an open loop look closed."""
    node, bus, _seen = controller
    for k in range(10):
        _step(node, bus, k * T, (0.0, 0.0))
    for k in range(10, 80):
        _step(node, bus, k * T, (0.0, 0.0), answer=False)
        node._on_quantized(QUANTIZED.fill(QUANTIZED.make(), (0.0, 0.0), 10**15))
    assert node.open_steps > 0 and node._closed_ns == 9 * T
