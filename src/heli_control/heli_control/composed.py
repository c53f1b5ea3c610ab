"""The sim graph composed in one process (one EventsExecutor): heli_sim, heli_controller, heli_quantizer."""

import sys

from heli_msgs_py.runner import run_nodes
from heli_sim.sim_node import SimNode

from .controller_node import ControllerNode
from .quantizer_node import QuantizerNode


def main(args=None):
    sys.exit(run_nodes([SimNode, ControllerNode, QuantizerNode], args=args))


if __name__ == "__main__":
    main()
