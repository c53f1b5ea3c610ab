"""A stalled loop process on the emulated board, separate hardware graph (issue 35): one node's process stopped
(SIGSTOP) at steady state, continued after 1 or 3 s (heli_bringup.stalls, as `heli bench --faults`).

The stalled controller or quantizer must not trip the rig, and 3 s after the resume it tracks within 2x of a run
without a stall over the same 2 s window; a stalled driver meets the board's HIL watchdog: a latched trip.

A separate real-time graph on this 2-core machine is load-sensitive (41-99 % of its commands arrive after the
driver's 1.5 ms wait on a busy day; docs/performance.md): its start-up transient alone has tripped a run without
any stall.  So a pair whose unstalled or stalled run ended before the stall is measured again (up to three times),
and the tracking comparison too; so is a run with most of its commands late (stale > 50 %: the body drifts to a
trip of its own, stall or none; a fresh-clone run saw 97 %). A trip *after* a stall in a run that kept up fails at
once.
"""

from __future__ import annotations

import pytest

from conftest import BASE_DOMAIN
from heli_bringup.stalls import compare, stall_run

ENV = {"ROS_DOMAIN_ID": str(BASE_DOMAIN + 2)}
ATTEMPTS = 3
#: A run with more commands late than this (%) is one the machine did not keep up with (docs/performance.md).
LOST_RUN_STALE_PCT = 50.0


@pytest.fixture(scope="module")
def unstalled():
    """A run without a stall, long enough for every window below; the machine's own figures if none is healthy."""
    seen = []
    for _ in range(ATTEMPTS):
        r = stall_run(None, 0.0, duration=18.0, env=ENV, track=True)
        if not r["tripped"] and "track" in r:
            return r["track"]
        seen.append({k: r.get(k) for k in ("tripped", "stale_pct", "answered_until_s", "error")})
    pytest.skip(f"no run without a stall finished on this machine in {ATTEMPTS} tries: {seen}")


@pytest.mark.parametrize("node, seconds", [("heli_controller", 1.0), ("heli_quantizer", 1.0),
                                           ("heli_controller", 3.0)])
def test_a_stalled_controller_or_quantizer_does_not_trip_and_tracks_again(unstalled, node, seconds):
    tries = []
    for _ in range(ATTEMPTS):
        r = stall_run(node, seconds, duration=14.0 + seconds, env=ENV, track=True)
        compare(r, unstalled)
        tries.append({k: r.get(k) for k in ("tripped", "stalled", "stall_start_s", "rms_z1", "unstalled_rms_z1",
                                            "ratio", "stale_pct", "exit_code", "tail")})
        if not r["stalled"]:
            # a start-up trip ended the run before the stall: no stall was tested.  A run that went by without
            # one is the stall runner's fault (it once no longer read the status line): never a skip
            assert r["tripped"] or r["exit_code"], f"the run went by without its stall: {tries[-1]}"
            continue
        if (r.get("stale_pct") or 0.0) > LOST_RUN_STALE_PCT:
            continue  # most commands late: the body drifts to a trip of its own, stall or none (measured again)
        assert not r["tripped"], f"tripped after the stall: {tries[-1]}"
        assert r["exit_code"] == 0 and r["stall_start_s"] is not None, tries[-1]
        if r["ratio"] <= 2.0:
            return
    if all(not t["stalled"] or (t["stale_pct"] or 0.0) > LOST_RUN_STALE_PCT for t in tries):
        pytest.skip(f"the machine did not keep up with the separate real-time graph in {ATTEMPTS} tries (a start-up "
                    f"trip, or stale > {LOST_RUN_STALE_PCT:g} %): {tries}")
    pytest.fail(f"{node} stalled {seconds:g} s: no try tracked within 2x of the unstalled run: {tries}")


def test_a_stalled_driver_meets_the_hil_watchdog_and_latches_a_trip():
    """The driver stopped past hil_watchdog_timeout (0.1 s): the emulated board puts 0 V out and the amplifiers
    off on its own; resumed, the driver latches the trip naming the watchdog and the run ends (exit 6)."""
    tries = []
    for _ in range(ATTEMPTS):
        r = stall_run("heli_driver", 0.5, duration=20.0, env=ENV)  # stopped at armed t ~ 6 s: 14 s to spare
        tries.append({k: r.get(k) for k in ("stalled", "tripped", "stale_pct")})
        # a run the machine did not keep up with (most commands late: the body drifts to an attitude trip of its
        # own before or during the stall) says nothing about the watchdog: measured again
        if r["stalled"] and not (r.get("stale_pct") or 0.0) > LOST_RUN_STALE_PCT:
            break
    else:
        if all((t["stale_pct"] or 0.0) > LOST_RUN_STALE_PCT for t in tries):
            pytest.skip(f"the machine did not keep up with the separate real-time graph in {ATTEMPTS} tries "
                        f"(stale > {LOST_RUN_STALE_PCT:g} %): {tries}")
    seen = {k: r.get(k) for k in ("stalled", "tripped", "exit_code", "stale_pct", "error", "tail")}
    assert r["stalled"] and r["tripped"].startswith("HIL watchdog expired"), seen
    assert r["exit_code"] != 0, seen  # 6 (a trip ended the run); the outputs were off from 0.1 s on, on the board
