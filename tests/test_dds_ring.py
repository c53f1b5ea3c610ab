"""DDS itself between processes: heli bench's round trip and the loop's ring of three."""

import os

import pytest

from conftest import BASE_DOMAIN
from heli_bringup.bench.ring import round_trip


def test_round_trip_between_two_processes():
    assert os.environ["ROS_DOMAIN_ID"] == str(BASE_DOMAIN)  # the child inherits this run's domain
    r = round_trip(1.0)
    assert r["round_trips"] > 100 and 0.0 < r["rtt_us_p50"] <= r["rtt_us_p99"]
    assert r["lockstep_ceiling_steps_per_s"] == pytest.approx(1e6 / (1.5 * r["rtt_us_p50"]))


def test_the_loop_s_ring_of_three_processes():
    """The lockstep ceiling, measured: a JointState and two arrays around three processes (two children,
    both reaped)."""
    r = round_trip(1.0, hops=3, kinds=("joint_state", "array", "array"), loop_writers=True)
    assert r["round_trips"] > 50 and 0.0 < r["rtt_us_p50"] <= r["rtt_us_p99"]
    assert r["steps_per_s"] == pytest.approx(1e6 / r["rtt_us_p50"])
