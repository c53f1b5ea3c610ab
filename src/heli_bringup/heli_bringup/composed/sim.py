"""The sim graph composed in one process (one EventsExecutor): heli_sim, heli_controller, heli_quantizer.

The loop's messages between them go through an intra-process bus (heli_nodekit.intra), and over
DDS to every observer outside the process.
"""

import sys
from functools import partial

from heli_control.controller_node import ControllerNode
from heli_control.quantizer_node import QuantizerNode
from heli_nodekit.intra import IntraProcessBus
from heli_nodekit.runner import run_nodes
from heli_sim.sim_node import SimNode


def main(args=None):
    bus = IntraProcessBus()
    sys.exit(run_nodes([partial(n, bus=bus) for n in (SimNode, ControllerNode, QuantizerNode)], args=args, bus=bus))


if __name__ == "__main__":
    main()
