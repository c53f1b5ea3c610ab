"""The graphs, as data: which nodes, from which modules, with which config files, in which stop order.

This module replaces launch files.  The orchestrator starts the recorder first, then every node
but the plant, then the plant; it stops them in the order listed here (plant first, so its input
goes to 0 before the controller disappears), the recorder last.
"""

from __future__ import annotations

from dataclasses import dataclass

from heli_msgs_py.interface import NODE_NAMES, expected_text

__all__ = ["NodeDef", "SIM_GRAPH", "HARDWARE_GRAPH", "GRAPHS", "COMPOSED_MODULES", "RECORDER", "LIVE", "ARM_SETTLE",
           "HOLD_SETS", "node_names", "expected_publishers"]


@dataclass(frozen=True)
class NodeDef:
    """One node of a graph: its ROS name, the module whose ``main`` runs it, its params files (in order)."""

    name: str
    module: str
    configs: tuple[str, ...]
    publishes: tuple[str, ...] = ()  # the loop topics it publishes (keys of TOPICS): nobody else may
    specs: str = ""  # "module:function" returning its ParamSpec list (to check --set / --params)


#: The simulated graph; the first node is the plant.
SIM_GRAPH = (
    NodeDef(NODE_NAMES["sim"], "heli_sim.sim_node", ("sim.yaml",), ("joint_states",), "heli_sim.sim_node:sim_specs"),
    NodeDef(NODE_NAMES["controller"], "heli_control.controller_node", ("controller.yaml",), ("voltage_command",),
            "heli_control.controller_params:controller_specs"),
    NodeDef(NODE_NAMES["quantizer"], "heli_control.quantizer_node", ("quantizer.yaml",), ("voltage_quantized",),
            "heli_control.quantizer_node:quantizer_specs"),
)
#: The hardware graph: the driver replaces the sim; hardware.yaml overrides the others' defaults.
HARDWARE_GRAPH = (
    NodeDef(NODE_NAMES["driver"], "heli_driver.driver_node", ("hardware.yaml",), ("joint_states",),
            "heli_driver.driver_params:driver_specs"),
    NodeDef(NODE_NAMES["controller"], "heli_control.controller_node", ("controller.yaml", "hardware.yaml"),
            ("voltage_command",), "heli_control.controller_params:controller_specs"),
    NodeDef(NODE_NAMES["quantizer"], "heli_control.quantizer_node", ("quantizer.yaml", "hardware.yaml"),
            ("voltage_quantized",), "heli_control.quantizer_node:quantizer_specs"),
)
GRAPHS = {"sim": SIM_GRAPH, "hardware": HARDWARE_GRAPH}
#: Each graph's three nodes in one process (``--composed``).
COMPOSED_MODULES = {"sim": "heli_bringup.composed.sim", "hardware": "heli_bringup.composed.hardware"}
#: The recorder: started first (so it hears every node from its first message), stopped last.
RECORDER = NodeDef(NODE_NAMES["recorder"], "heli_bag.recorder_node", (), (),
                   "heli_bag.recorder_node:recorder_specs")
#: The live view (run --live): Foxglove's WebSocket protocol, its own process like the recorder.
LIVE = NodeDef(NODE_NAMES["live"], "heli_foxglove.live_node", (), (), "heli_foxglove.live_node:live_specs")
#: Seconds between "graph up" and arming the driver (run hardware --arm / --emulated).
ARM_SETTLE = 1.0
#: The first arming on a new rig (run hardware --hold): regulation to pitch = yaw = 0, no reference to follow;
#: the full reference is a second, explicit step (heli param set heli_controller reference_amplitude ...).
HOLD_SETS = ("heli_controller.reference_amplitude=[0.0,0.0]",)


def node_names(graph) -> tuple[str, ...]:
    """The names of ``graph``'s nodes, plant first."""
    return tuple(n.name for n in graph)


def expected_publishers(graph) -> str:
    """The ``expected_publishers`` parameter every loop node of ``graph`` gets: who publishes what."""
    key = {v: k for k, v in NODE_NAMES.items()}
    return expected_text({topic: key[n.name] for n in graph for topic in n.publishes})
