"""The algorithm core never imports rclpy (STYLE.md, pattern 1)."""

import subprocess
import sys

CORE = [
    "heli_sim.model",
    "heli_control.quantizer",
    "heli_control.rbf",
    "heli_control.reference",
    "heli_control.irlc",
    "heli_control.pd",
    "heli_control.controllers",
    "heli_control.experiment",
    "heli_control.figures",
    "heli_msgs_py.bag",
    "heli_driver.safety",
    "heli_driver.board",
    "heli_driver.emulated_hil",
]

PROBE = """
import sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy" or name.startswith("rclpy."):
            raise ImportError("rclpy is blocked in the algorithm core: " + name)
sys.meta_path.insert(0, Block())
import importlib
for m in sys.argv[1:]:
    importlib.import_module(m)
assert not any(k == "rclpy" or k.startswith("rclpy.") for k in sys.modules)
print("ok")
"""


def test_core_imports_without_rclpy():
    r = subprocess.run([sys.executable, "-c", PROBE, *CORE], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "ok"


def test_the_block_itself_works():
    r = subprocess.run([sys.executable, "-c", PROBE, "rclpy"], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0 and "blocked" in r.stderr
