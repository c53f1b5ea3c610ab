"""Which measurement stamps to believe (no ROS): one stray message costs at most itself.

The genuine stream of /heli/joint_states advances by one plant period per message (the sim and the
driver stamp sample ``k`` with ``k T``); a re-sent measurement repeats its stamp.  A stray message
(another graph, a typo'd ``ros2 topic pub``) can carry any stamp.  The rule:

* a stamp that follows the believed one by more than 0 and at most ``step_limit`` is believed —
  ``step_limit`` is ``jump_factor`` times the last believed step (before there is one: ``max_gap``);
  so is a longer step forward to a stamp that is not ahead of the stream's own clock: in real time
  the stamps advance with wall time, so ``stamp - arrival`` (a constant minus the delivery latency)
  never exceeds the largest value seen so far by more than a period — true of a reader that stalled
  or lagged and lost messages, and of a driver re-armed after a pause, never of a stamp from the
  future;
* the believed stamp again is a repeat (answered again, nothing learned);
* anything else — backwards, or a jump further ahead than the time it took — is not believed on its own: it becomes a
  *candidate* stream, and is believed only once ``confirm`` messages in a row continue it (each
  0 < step <= ``max_gap`` after the previous) with no message of the believed stream in between.
  Then the candidate is the stream (a restarted plant: its stamps went back to 0).

So a stray future stamp, or three identical strays, are rejected and the genuine stream goes on;
a plant that really jumped without the time to match is followed after ``confirm`` messages.
"""

from __future__ import annotations

__all__ = ["StampGate", "Lateness", "BELIEVED", "REPEAT", "UNCONFIRMED", "SWITCHED"]

BELIEVED, REPEAT, UNCONFIRMED, SWITCHED = "believed", "repeat", "unconfirmed", "switched"


class StampGate:
    """Classifies each measurement stamp (ns) as believed, a repeat, unconfirmed, or a switch to a
    confirmed new stream (``jumped`` then tells the step from the old believed stamp, ns)."""

    def __init__(self, max_gap_ns: int, confirm: int = 3, jump_factor: float = 3.0):
        self.max_gap_ns = int(max_gap_ns)
        self.confirm = int(confirm)
        self.jump_factor = float(jump_factor)
        self.last_ns: int | None = None  # the believed stream's stamp
        self.step_ns: int | None = None  # its last step
        self._cand_ns: int | None = None
        self._cand_count = 0
        self._cand_first: int | None = None
        self.jumped = 0  # on SWITCHED: the new stamp minus the old believed one
        self.switched_from: int | None = None
        self._lead: float | None = None  # the largest stamp - arrival seen in the stream (s): its clock

    def reset(self) -> None:
        """Forget the stream (a controller restart): the next stamp is believed."""
        self.last_ns = self.step_ns = self._cand_ns = None
        self._cand_count = 0

    def _limit(self) -> int:
        if self.step_ns is None:
            return self.max_gap_ns
        return max(int(self.step_ns * self.jump_factor), 1)

    def classify(self, ns: int, now: float) -> str:
        """What ``ns``, arriving at ``now`` (monotonic s), is; the gate's state moves on only for
        believed and switched stamps (and the candidate's)."""
        if self.last_ns is None:
            self.last_ns, self._lead = ns, ns * 1e-9 - now
            return BELIEVED
        step = ns - self.last_ns
        if step == 0:
            return REPEAT
        limit = self._limit()
        # a longer step may not bring the stamp ahead of the stream's clock (give or take one period)
        slack = (self.step_ns if self.step_ns is not None else limit) * 1e-9
        lead = ns * 1e-9 - now
        if 0 < step <= limit or (0 < step and lead <= self._lead + slack):
            if step <= limit:
                self.step_ns = step
            self.last_ns, self._lead = ns, max(self._lead, lead)
            self._cand_ns, self._cand_count = None, 0
            return BELIEVED
        if self._cand_ns is not None and 0 < ns - self._cand_ns <= self.max_gap_ns:
            self._cand_count += 1
            cand_step = ns - self._cand_ns
            self._cand_ns = ns
            if self._cand_count >= self.confirm:
                self.switched_from, self.jumped = self.last_ns, ns - self.last_ns
                self.last_ns, self.step_ns, self._lead = ns, cand_step, lead
                self._cand_ns, self._cand_count = None, 0
                return SWITCHED
            return UNCONFIRMED
        self._cand_ns, self._cand_count = ns, 1
        if self.confirm <= 1:
            self.switched_from, self.jumped = self.last_ns, ns - self.last_ns
            self.last_ns, self.step_ns, self._cand_ns, self._cand_count, self._lead = ns, None, None, 0, lead
            return SWITCHED
        return UNCONFIRMED


class Lateness:
    """How much later than the stream's best a real-time measurement arrives (s): ``stamp - arrival`` is a
    constant less the delivery time, so its running maximum less the value now is the extra delay -- a
    backlog delivered after the reader stalled arrives seconds late.  The maximum forgets ``drift`` s per
    s of arrival time, so a board clock slower than the host's (ppm) never makes a stream late by itself.

    Strays cannot make the genuine stream late: a stamp more than ``jump`` s ahead of the stream's clock is
    not late and moves nothing, unless ``confirm`` such stamps come in a row (a new stream); a stamp before
    the last one starts over (a restarted stream).  Either way the error is toward answering."""

    def __init__(self, drift: float = 1e-3, jump: float = 0.25, confirm: int = 3):
        self.drift, self.jump, self.confirm = drift, jump, confirm
        self._best: float | None = None
        self._at = 0.0
        self._last = 0.0
        self._ahead = 0

    def reset(self) -> None:
        self._best = None

    def __call__(self, stamp_s: float, now: float) -> float:
        lead = stamp_s - now
        if self._best is not None and lead > self._best + self.jump:
            self._ahead += 1
            if self._ahead < self.confirm:
                return 0.0  # ahead of the stream's own clock: a stray, or the first of a new stream
            self._best = None
        self._ahead = 0
        if self._best is None or stamp_s < self._last:
            self._best, self._at, self._last = lead, now, stamp_s
            return 0.0
        self._best = max(lead, self._best - self.drift * max(now - self._at, 0.0))
        self._at, self._last = now, stamp_s
        return self._best - lead
