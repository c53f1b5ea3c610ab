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
# Under pytest-xdist (scripts/test runs the graph tier on several workers) the workers of one run take
# consecutive slots after their controller's, so they never share a domain with each other.
_WORKERS = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
_WORKER = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:])
_RUN_PID = os.getppid() if "PYTEST_XDIST_WORKER" in os.environ else os.getpid()
BASE_DOMAIN = 1 + ((_RUN_PID % (33 // _WORKERS)) * _WORKERS + _WORKER) * 3
os.environ["ROS_DOMAIN_ID"] = str(BASE_DOMAIN)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
for _k in ("FASTDDS_BUILTIN_TRANSPORTS", "FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
    os.environ.pop(_k, None)  # the graph's own transport choice (heli_nodekit/dds.py), not the caller's
#: The environment as a lab user's shell has it (rmw's LOCALHOST, with Fast DDS's shared memory).
PLAIN_ENV = dict(os.environ)
from heli_nodekit import dds  # noqa: E402

dds.apply()  # the probes of this process and every process a test starts: UDP, as the graph's own


#: Each test module's tier (pytest.ini's markers), in the order scripts/test runs them: a new module must be
#: named here (collection fails otherwise), so no test falls outside every tier.  scripts/test runs ``node``,
#: ``graph`` and ``install`` on three workers side by side (nothing there judges the wall clock), ``realtime``
#: and ``root`` one test at a time with nothing beside them (their figures are the wall clock's).
TIERS = {
    "unit": ("test_bag_format", "test_batch", "test_batch_kernel", "test_bench", "test_identify", "test_learned",
             "test_board", "test_cli_args", "test_front_door",
             "test_house", "test_irlc", "test_lint", "test_loop", "test_model", "test_no_rclpy", "test_orchestrate",
             "test_pages", "test_presets", "test_quantizer", "test_rbf", "test_safety", "test_sensor", "test_stamps",
             "test_sweep",
             "test_two_hosts_plan", "test_verdict", "test_figures", "test_geometry"),
    "node": ("test_driver_node", "test_fuzz", "test_interface", "test_intra", "test_resume"),
    "graph": ("test_bag", "test_cli", "test_dds", "test_dds_ring", "test_demo", "test_graph", "test_identify_run",
              "test_integrity",
              "test_live", "test_live_3d", "test_warm_start"),
    "install": ("test_install",),
    "realtime": ("test_checklist", "test_driver", "test_lifecycle", "test_live_graph", "test_rig_check", "test_stalls"),
    "root": ("test_two_hosts",),
}
TIER_OF = {module: tier for tier, modules in TIERS.items() for module in modules}


def pytest_collection_modifyitems(config, items):
    """Mark each test with its module's tier, and run the tiers in TIERS's order (the fast one first)."""
    order = list(TIERS)
    unknown = sorted({item.module.__name__ for item in items if item.module.__name__ not in TIER_OF})
    if unknown:
        raise pytest.UsageError(f"tests/conftest.py TIERS names no tier for {', '.join(unknown)}")
    for item in items:
        item.add_marker(getattr(pytest.mark, TIER_OF[item.module.__name__]))
    items.sort(key=lambda item: order.index(TIER_OF[item.module.__name__]))


def assert_metrics_equal(m: dict, b: dict, rel: float, abs_: float) -> None:
    """Every metric of ``b`` (a batch run's) equal in ``m`` (a report's); the wall times per step are not in a bag."""
    import math

    import pytest

    from heli_bringup.tables import TIMINGS

    for k, v in b.items():
        if k in TIMINGS:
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


def heli_in_process(capsys, *argv) -> tuple[int, str, str]:
    """``heli ARGV`` in this process: (exit code, stdout, stderr)."""
    from heli_bringup.cli import main

    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err
