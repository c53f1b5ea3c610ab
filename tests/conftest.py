"""Shared fixtures: every test run gets its own ROS domain, discovery stays on this machine."""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: The heli command, as the installed console entry point runs it (same interpreter as the tests).
HELI = [sys.executable, "-m", "heli_bringup"]

# Three domains per pytest process (Fast DDS allows 0..232; keep clear of 0, the default):
# BASE for in-process graphs, BASE + 1 for the shared real-time graph, BASE + 2 for graphs a test kills.
BASE_DOMAIN = 20 + (os.getpid() % 60) * 3
os.environ["ROS_DOMAIN_ID"] = str(BASE_DOMAIN)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
