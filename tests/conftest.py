"""Shared fixtures: every test run gets its own ROS domain, discovery stays on this machine."""

import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
#: The heli command, as the installed console entry point runs it (same interpreter as the tests).
HELI = [sys.executable, "-m", "heli_bringup"]

# Three domains per pytest process: BASE for in-process graphs, BASE + 1 for the shared real-time graph,
# BASE + 2 for graphs a test kills.  1..99: clear of 0 (the default) and below 102, where a domain's UDP ports
# (7400 + 250 domain + ...) enter Linux's ephemeral range (32768-60999: any socket may hold one); ROS 2's
# advice is 0..101, and since the graph's data goes over UDP (heli_nodekit/dds.py) it matters for every message.
BASE_DOMAIN = 1 + (os.getpid() % 33) * 3
os.environ["ROS_DOMAIN_ID"] = str(BASE_DOMAIN)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
for _k in ("FASTDDS_BUILTIN_TRANSPORTS", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
    os.environ.pop(_k, None)  # the graph's own transport choice (heli_nodekit/dds.py), not the caller's
#: The environment as a lab user's shell has it (rmw's LOCALHOST, with Fast DDS's shared memory).
PLAIN_ENV = dict(os.environ)
from heli_nodekit import dds  # noqa: E402

dds.apply()  # the probes of this process and every process a test starts: UDP, as the graph's own


def assert_metrics_equal(m: dict, b: dict, rel: float, abs_: float) -> None:
    """Every metric of ``b`` (a batch run's) equal in ``m`` (a report's); the wall time per step is not in a bag."""
    import math

    import pytest

    for k, v in b.items():
        if k == "controller_us_median":
            continue
        if isinstance(v, float):
            assert (math.isnan(v) and math.isnan(m[k])) or m[k] == pytest.approx(v, rel=rel, abs=abs_), k
        else:
            assert m[k] == v, k



@pytest.fixture
def fresh_emulated_boards():
    """No emulated board open or left expired by an earlier test (heli_driver.emulated_hil's module state)."""
    from heli_driver import emulated_hil

    emulated_hil._OPEN_BOARDS.clear()
    emulated_hil._LEFT_EXPIRED.clear()
    yield
    emulated_hil._OPEN_BOARDS.clear()
    emulated_hil._LEFT_EXPIRED.clear()
