"""Shared fixtures: every test run gets its own ROS domain, discovery stays on this machine."""

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "scripts"))  # orchestrate.py

# One domain per pytest process (0..101 usable with Fast DDS; keep clear of 0, the default).
os.environ["ROS_DOMAIN_ID"] = str(10 + os.getpid() % 90)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
