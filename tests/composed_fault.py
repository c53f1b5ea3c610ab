"""The composed hardware graph (heli_bringup.composed.hardware's nodes, bus and runner) with a controller that
fails after ``AFTER`` steps — a stand-in for a bug in the controller, the only thing not real here:
``python composed_fault.py raise|silent AFTER --ros-args ...``.  SIGUSR1 prints every thread's stack
(a test that times out asks for it before it kills the process)."""

import faulthandler
import signal
import sys
from functools import partial

from heli_control.controller_node import ControllerNode
from heli_control.quantizer_node import QuantizerNode
from heli_driver.driver_node import DriverNode
from heli_nodekit.intra import IntraProcessBus
from heli_nodekit.runner import run_nodes


def faulty(mode: str, after: int):
    class FaultyController(ControllerNode):
        answered_ns = None

        def _on_joint_state(self, msg):
            if self.steps >= after:
                if mode == "raise":
                    raise RuntimeError("injected controller bug")
                if self.answered_ns is not None:  # silent: it stops answering (said once, with the last stamp)
                    print(f"faulty controller: silent after the measurement stamped {self.answered_ns} ns",
                          flush=True)
                    self.answered_ns = None
                return
            super()._on_joint_state(msg)
            self.answered_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    return FaultyController


if __name__ == "__main__":
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    mode, after = sys.argv[1], int(sys.argv[2])
    bus = IntraProcessBus(threaded=True)
    nodes = [partial(faulty(mode, after), bus=bus), partial(QuantizerNode, bus=bus), partial(DriverNode, bus=bus)]
    sys.exit(run_nodes(nodes, args=sys.argv[3:]))
