"""The stamp gate (heli_msgs_py.stamps): which measurement stamps a controller believes."""

from hypothesis import given, settings
from hypothesis import strategies as st

from heli_msgs_py.stamps import BELIEVED, REPEAT, SWITCHED, UNCONFIRMED, StampGate

T = 2_000_000  # 2 ms
GAP = 100_000_000  # max_step_gap 0.1 s


def feed(gate, stamps, dt_wall=0.002, t0=100.0):
    """Classify ``stamps`` arriving ``dt_wall`` apart (s)."""
    return [gate.classify(ns, t0 + i * dt_wall) for i, ns in enumerate(stamps)]


def test_the_genuine_stream_and_a_repeat():
    g = StampGate(GAP)
    assert feed(g, [0, T, 2 * T, 2 * T, 3 * T]) == [BELIEVED, BELIEVED, BELIEVED, REPEAT, BELIEVED]


def test_one_stray_future_stamp_costs_only_itself():
    """The issue's repro: a stamp of 1000 s among the genuine ones."""
    g = StampGate(GAP)
    stamps = [k * T for k in range(10)] + [1000 * 10**9] + [k * T for k in range(10, 20)]
    v = feed(g, stamps)
    assert v[10] == UNCONFIRMED and v.count(UNCONFIRMED) == 1 and v.count(BELIEVED) == 20


def test_three_identical_strays_never_confirm_themselves():
    g = StampGate(GAP)
    stamps = [0, T, 10**12, 10**12, 10**12, 2 * T, 3 * T]
    assert feed(g, stamps) == [BELIEVED, BELIEVED, UNCONFIRMED, UNCONFIRMED, UNCONFIRMED, BELIEVED, BELIEVED]


def test_a_stray_just_ahead_is_not_believed_without_the_wall_time_to_match():
    g = StampGate(GAP)
    v = feed(g, [0, T, 2 * T, 2 * T + 50_000_000, 3 * T, 4 * T])
    assert v == [BELIEVED, BELIEVED, BELIEVED, UNCONFIRMED, BELIEVED, BELIEVED]


def test_a_reader_that_stalled_and_lost_messages_goes_on():
    """In real time a stall of 20 ms loses the messages in between: the jump took as long as it says."""
    g = StampGate(GAP)
    assert [g.classify(ns, t) for ns, t in [(0, 0.0), (T, 0.002), (2 * T, 0.004), (12 * T, 0.026),
                                            (13 * T, 0.0261)]] == [BELIEVED] * 5


def test_a_jump_ahead_without_the_time_to_match_is_followed_after_three_measurements():
    """Stamps 5 s ahead arriving 2 ms apart: not believed on their own, confirmed by three in a row."""
    g = StampGate(GAP)
    after = 5 * 10**9
    v = feed(g, [0, T, 2 * T, after, after + T, after + 2 * T, after + 3 * T])
    assert v == [BELIEVED, BELIEVED, BELIEVED, UNCONFIRMED, UNCONFIRMED, SWITCHED, BELIEVED]
    assert g.jumped == after + 2 * T - 2 * T and g.last_ns == after + 3 * T


def test_a_restarted_plant_going_back_to_zero_is_followed():
    g = StampGate(GAP)
    v = feed(g, [10 * T, 11 * T, 0, T, 2 * T, 3 * T])
    assert v == [BELIEVED, BELIEVED, UNCONFIRMED, UNCONFIRMED, SWITCHED, BELIEVED] and g.jumped < 0


@settings(max_examples=200, deadline=None)
@given(strays=st.lists(st.tuples(st.integers(10, 400), st.integers(-(10**15), 10**15)), max_size=30))
def test_strays_anywhere_never_lock_the_genuine_stream_out(strays):
    """Any number of single strays with any stamps, inserted anywhere after the first ten steps of a genuine
    stream of 400 (none two in a row): at most two genuine messages are not believed."""
    genuine = [k * T for k in range(400)]
    at = {}
    for pos, ns in strays:
        at.setdefault(pos, ns)  # one stray per position: strays never come three in a row
    seq, kinds = [], []  # (stamp, wall time): the genuine stream arrives in real time, a stray between two
    for k, ns in enumerate(genuine):
        if k in at and k >= 10:
            seq.append((at[k], 100.0 + k * 0.002 - 0.001))
            kinds.append("stray")
        seq.append((ns, 100.0 + k * 0.002))
        kinds.append("genuine")
    g = StampGate(GAP)
    v = [g.classify(ns, t) for ns, t in seq]
    lost = [i for i, (kind, verdict) in enumerate(zip(kinds, v)) if kind == "genuine" and verdict != BELIEVED]
    assert len(lost) <= 2, (lost, [seq[i][0] for i in lost])


def test_a_stray_as_the_second_message_costs_three():
    """Before the stream's step is known (its second message) a stray a few periods ahead is believed, and
    the genuine messages up to its stamp are lost: three here (docs/graph.md, "Topics"). Found by the property test."""
    g = StampGate(GAP)
    v = feed(g, [0, 3 * T, T, 2 * T, 3 * T, 4 * T])
    assert v == [BELIEVED, BELIEVED, UNCONFIRMED, UNCONFIRMED, REPEAT, BELIEVED]


def test_a_jump_that_took_as_long_is_believed_at_once():
    """A driver re-armed after 5 s, or a reader that stalled 300 ms: the stamps moved by the time that
    passed, so the next one is believed at once (the controller restarts for the re-arm, as before)."""
    g = StampGate(GAP)
    v = [g.classify(ns, t) for ns, t in [(0, 0.0), (T, 0.002), (2 * T, 0.004), (5 * 10**9, 5.004),
                                         (5 * 10**9 + T, 5.006), (5 * 10**9 + 150 * T, 5.31)]]
    assert v == [BELIEVED] * 6


def test_a_lagging_reader_that_lost_messages_goes_on():
    """A reader that stalled 200 ms after message 50 and keeps the newest 10 of its queue: message 50 is
    taken 200 ms late, then 141..150 back to back (no wall time between them, 90 lost), yet none is ahead
    of the stream's clock: each was published before it was taken."""
    g = StampGate(GAP)
    arrivals = [(k * T, 0.0001 + k * 0.002) for k in range(50)]  # on time, 0.1 ms latency
    arrivals.append((50 * T, 0.3001))  # taken 200 ms late; messages up to 150 were published meanwhile
    arrivals += [((141 + i) * T, 0.3002 + i * 1e-5) for i in range(10)]
    assert [g.classify(ns, t) for ns, t in arrivals] == [BELIEVED] * 61
