"""The driver node in this process (no board loop timing judged): what its lifecycle leaves behind."""

from __future__ import annotations

import gc

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from conftest import BASE_DOMAIN


def test_a_configure_after_start_leaves_the_collector_nothing_big_to_walk():
    """heli run configures the driver after start: the board, the plant model and the modules the board imports
    are made then, after the runner froze its start-up heap.  Left to the collector they were 123k objects and a
    58-75 ms full collection, pausing the loop thread toward the HIL watchdog's 100 ms (the two-host link test
    failed 5 of 6 runs); configure freezes them as the runner does at start (heli_nodekit.runner.freeze_heap)."""
    from heli_driver.driver_node import DriverNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=BASE_DOMAIN)
    drv = DriverNode(context=ctx, parameter_overrides=[Parameter("board", value="emulated"),
                                                       Parameter("initial_state", value="unconfigured")])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(drv)
    try:
        gc.collect()
        gc.freeze()
        before = len(gc.get_objects())
        assert drv.trigger_configure().to_label() == "transition_success" and drv.lifecycle_state == "inactive"
        made = len(gc.get_objects()) - before
        assert made < 5000, f"{made} objects left to the collector after configure"
    finally:
        drv.on_exit()
        ex.shutdown()
        drv.destroy_node()
        rclpy.try_shutdown(context=ctx)
        gc.unfreeze()
    assert drv.lifecycle_state == "finalized" and not drv.loop.board.is_open
