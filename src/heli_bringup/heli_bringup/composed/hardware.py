"""The hardware graph composed in one process: heli_driver, heli_controller, heli_quantizer.

Three nodes (each with its own name, parameters, services and /diagnostics, as in separate
processes) and one executor for their parameters, services and timers.  The loop does not go
through the executor: the driver's board loop thread publishes the measurement on a threaded
intra-process bus (heli_nodekit.intra) and drains it at once, so the controller and the quantizer
answer on that thread and the command is back before the loop waits for it — read, control,
quantize, write in one thread, as ros2_control runs a hardware interface.  Observers outside the
process (recorder, ros2 topic echo, Foxglove) get every loop message over DDS.

Safety in this shape (tests/test_driver.py): an exception in the controller or the quantizer ends
the board loop (0 V, amplifiers off, board closed, Exit.LOOP_CRASH), a silent controller meets the command
watchdog and a stalled process the HIL watchdog.
"""

import sys
from functools import partial

from heli_control.controller_node import ControllerNode
from heli_control.quantizer_node import QuantizerNode
from heli_driver.driver_node import DriverNode
from heli_nodekit.intra import IntraProcessBus
from heli_nodekit.runner import run_nodes


def main(args=None):
    bus = IntraProcessBus(threaded=True)  # drained by the driver's loop thread, never by the executor
    # the driver last: configured in its constructor (initial_state inactive | active), its board loop starts with
    # the executor, and the others subscribe to the bus first; heli run starts it unconfigured and drives its
    # lifecycle through the standard services, as it does a separate driver
    nodes = [partial(ControllerNode, bus=bus), partial(QuantizerNode, bus=bus), partial(DriverNode, bus=bus)]
    sys.exit(run_nodes(nodes, args=args))


if __name__ == "__main__":
    main()
