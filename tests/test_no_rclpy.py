"""The algorithm core and the driver's loop never import rclpy or a ROS interface package."""

import subprocess
import sys

CORE = [
    "heli_sim.model",
    "heli_control.quantizer",
    "heli_control.rbf",
    "heli_control.reference",
    "heli_control.irlc_kernel",
    "heli_control.irlc",
    "heli_control.pd",
    "heli_control.controllers",
    "heli_control.experiment",
    "heli_control.figures",
    "heli_bag.storage",
    "heli_nodekit.stats",
    "heli_driver.hil_facts",
    "heli_driver.safety",
    "heli_driver.board",
    "heli_driver.emulated_hil",
    "heli_driver.loop",
]

PROBE = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        top = name.split(".")[0]
        if top in ("rclpy", "rcl_interfaces", "builtin_interfaces") or top.endswith(("_msgs", "_srvs")):
            raise ImportError("ROS is blocked in the algorithm core: " + name)
sys.meta_path.insert(0, Block())
import importlib
for m in sys.argv[1:]:
    importlib.import_module(m)
assert not any(k.split(".")[0] == "rclpy" or k.split(".")[0].endswith("_msgs") for k in sys.modules)
print("ok")
"""


def test_core_imports_without_rclpy():
    r = subprocess.run([sys.executable, "-c", PROBE, *CORE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


def test_the_block_itself_works():
    r = subprocess.run([sys.executable, "-c", PROBE, "rclpy"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "blocked" in r.stderr
    r = subprocess.run([sys.executable, "-c", PROBE, "diagnostic_msgs.msg"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode != 0 and "blocked" in r.stderr
