"""Hysteresis quantizer (6) and its decomposition (7): property tests."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heli_control.quantizer import HysteresisQuantizer, QuantizerConfigError

inputs = st.lists(st.floats(min_value=-60.0, max_value=60.0, allow_nan=False), min_size=1, max_size=200)
deltas = st.floats(min_value=0.01, max_value=0.5)
u_mins = st.floats(min_value=0.05, max_value=3.0)
modes = st.sampled_from(["relay", "literal"])


def run(q, seq):
    """Quantize a scalar sequence on channel 0 (channel 1 gets its negation)."""
    return np.array([q([u, -u]) for u in seq])


def in_Uh(y, delta, u_min):
    """y in U_h = {0, +-u_i, +-u_i (1+delta)}, u_i = rho^(1-i) u_min (independent of the implementation)."""
    if y == 0.0:
        return True
    rho = (1 - delta) / (1 + delta)
    for base in (abs(y), abs(y) / (1 + delta)):
        i = 1 + math.log(base / u_min) / math.log(1 / rho)
        if i > 0.5 and abs(i - round(i)) < 1e-6:
            return True
    return False


@settings(max_examples=200, deadline=None)
@given(seq=inputs, delta=deltas, u_min=u_mins, mode=modes)
def test_outputs_in_Uh(seq, delta, u_min, mode):
    out = run(HysteresisQuantizer(delta, u_min, mode=mode), seq)
    assert all(in_Uh(y, delta, u_min) for y in out[:, 0])


@settings(max_examples=200, deadline=None)
@given(seq=inputs, delta=deltas, u_min=u_mins, mode=modes)
def test_decomposition_eq7(seq, delta, u_min, mode):
    """H(u) = m u + n with 1 - delta <= m <= 1 + delta and |n| <= u_min (n = 0 when H != 0)."""
    out = run(HysteresisQuantizer(delta, u_min, mode=mode), seq)
    for u, h in zip(seq, out[:, 0]):
        if h == 0.0:
            assert abs(u) <= u_min * (1 + 1e-12)  # m = 1, n = -u
        else:
            m = h / u
            assert 1 - delta - 1e-12 <= m <= 1 + delta + 1e-12


@settings(max_examples=100, deadline=None)
@given(seq=inputs, delta=deltas, u_min=u_mins, mode=modes)
def test_odd_symmetry(seq, delta, u_min, mode):
    out = run(HysteresisQuantizer(delta, u_min, mode=mode), seq)
    np.testing.assert_array_equal(out[:, 1], -out[:, 0])


@settings(max_examples=100, deadline=None)
@given(seq=inputs, limit=st.floats(min_value=1.0, max_value=40.0), mode=modes)
def test_limit_caps_output_and_keeps_eq7_below_it(seq, limit, mode):
    delta, u_min = 0.025, 0.6
    out = run(HysteresisQuantizer(delta, u_min, mode=mode, limit=limit), seq)
    assert np.all(np.abs(out) <= limit)
    for u, h in zip(seq, out[:, 0]):
        if h != 0.0 and abs(u) <= limit:
            assert 1 - delta - 1e-12 <= h / u <= 1 + delta + 1e-12


@pytest.mark.parametrize("mode", ["relay", "literal"])
def test_hysteresis_switch_points_differ(mode):
    """Rising through the dead zone switches on above u_min, falling back switches off below u_min/(1+delta)."""
    delta, u_min = 0.025, 0.6
    q = HysteresisQuantizer(delta, u_min, mode=mode)
    up = np.linspace(0.0, 1.0, 2001)
    down = up[::-1]
    on = next(u for u in up if q([u, 0.0])[0] != 0.0)
    off = next(u for u in down if q([u, 0.0])[0] == 0.0)
    assert on > u_min >= u_min / (1 + delta) > off
    assert on - off > 0.01  # a real band, not a single threshold


def test_relay_holds_inside_band_literal_toggles():
    """Noise inside one band: the relay reading never switches, the literal one does (docs/algorithm.md,
    Hysteresis quantizer)."""
    rng = np.random.default_rng(0)
    seq = 5.0 + 0.02 * rng.standard_normal(1000)
    relay = HysteresisQuantizer(0.025, 0.6, mode="relay")
    literal = HysteresisQuantizer(0.025, 0.6, mode="literal")
    run(relay, seq)
    run(literal, seq)
    # switch-on, then at most one more switch if the first sample sat at the top of its band
    assert relay.changes[0] <= 2
    assert literal.changes[0] > 100


def test_behaviour_at_zero():
    q = HysteresisQuantizer(0.025, 0.6)
    assert list(q([0.0, 0.0])) == [0.0, 0.0]  # start-up output is 0
    assert q([3.0, -3.0])[0] > 0
    assert list(q([0.0, 0.0])) == [0.0, 0.0]  # back to 0 from any level
    assert q([-3.0, 3.0])[0] < 0  # a sign change goes through the dead zone


def test_u_dot_zero_holds_output():
    q = HysteresisQuantizer(0.025, 0.6, mode="literal")
    first = q([2.0, 2.0])
    assert np.array_equal(q([2.0, 2.0]), first)


def test_known_levels():
    """u_1 = u_min, u_1 (1+delta), u_2 = u_min / rho, ... with rho = (1-delta)/(1+delta)."""
    q = HysteresisQuantizer(0.025, 0.6)
    rho = 0.975 / 1.025
    assert q([0.61, 0.0])[0] == pytest.approx(0.6)  # rising into (u_1, u_1/(1-delta))
    q.reset()
    assert q([0.6 / 0.975 + 1e-6, 0.0])[0] == pytest.approx(0.6 * 1.025)
    q.reset()
    assert q([0.6 / rho + 1e-6, 0.0])[0] == pytest.approx(0.6 / rho)


@pytest.mark.parametrize("kwargs, match", [
    ({"delta": 0.0}, "delta"), ({"delta": 1.0}, "delta"), ({"u_min": 0.0}, "u_min"),
    ({"u_min": -1.0}, "u_min"), ({"mode": "other"}, "mode"), ({"limit": 0.0}, "limit"),
])
def test_bad_config_refused(kwargs, match):
    with pytest.raises(QuantizerConfigError, match=match):
        HysteresisQuantizer(**kwargs)


def test_non_finite_input_refused_and_state_kept():
    q = HysteresisQuantizer()
    before = q([5.0, 5.0])
    with pytest.raises(ValueError, match="not finite"):
        q([math.nan, 1.0])
    assert np.array_equal(q([5.0, 5.0]), before)
