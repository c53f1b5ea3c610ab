"""heli_quantizer: H(u) of every /heli/voltage_command, published on /heli/voltage_quantized."""

from __future__ import annotations

import math
import time

from std_msgs.msg import Float64MultiArray

from heli_msgs_py.interface import COMMAND, LOOP_READERS, QUANTIZED
from heli_msgs_py.stamps import Lateness
from heli_nodekit.guard import expected_spec, loop_reader_spec
from heli_nodekit.loop_node import LoopNode
from heli_nodekit.params import ParamSpec
from heli_nodekit.runner import main_for
from heli_sim.model import VOLTAGE_LIMIT

from .quantizer import DELTA, MODE, MODES, TABLE_MAX, U_MIN, HysteresisQuantizer

__all__ = ["QuantizerNode", "quantizer_specs", "main"]


def quantizer_specs() -> list[ParamSpec]:
    return [
        ParamSpec("delta", DELTA, "delta of (6), in (0, 1)", lo=1e-6, hi=0.999),
        ParamSpec("u_min", U_MIN, "dead zone u_min of (6), V", lo=1e-6, hi=100.0),
        ParamSpec("mode", MODE, "reading of (6) for sampled inputs: relay | literal",
                  choices=MODES, read_only=True),
        expected_spec(),
        loop_reader_spec(),
        ParamSpec("max_command_age", 0.0, "real time: a command arriving this much later than the stream's best is "
                  "a stale backlog, not answered, s (0: answer every one, as lockstep needs)", lo=0.0, hi=10.0),
        ParamSpec("limit", VOLTAGE_LIMIT, "output cap, V (the controller's voltage_limit; inf: none)", lo=1e-6,
                  hi=math.inf),
    ]


def _build(v: dict) -> HysteresisQuantizer:
    return HysteresisQuantizer(v["delta"], v["u_min"], mode=v["mode"], limit=v["limit"])


class QuantizerNode(LoopNode):
    """Reads the controller's commands, answers each with H(u), stamped as the measurement it answers."""

    def __init__(self, bus=None, **kwargs):
        super().__init__("quantizer", bus, **kwargs)
        self.live_parameters(quantizer_specs(), _build)
        self.quantizer = self.live.snapshot
        self.watch_publishers(self.live.values["expected_publishers"])
        self.steps = 0
        self.late = 0  # commands not answered: a backlog older than max_command_age (after this node stalled)
        self._lateness = Lateness()
        self._out = QUANTIZED.make()
        self._pub = self.loop_publisher(Float64MultiArray, "voltage_quantized")
        self.loop_subscription(Float64MultiArray, "voltage_command", self._on_command,
                               LOOP_READERS[self.live.values["loop_reader"]])
        self.report_every(1.0)

    def _on_command(self, msg: Float64MultiArray) -> None:
        parsed = self.take("voltage_command", self._read_command, msg)
        if parsed is None:
            return
        u, ns = parsed
        max_age = self.live.values["max_command_age"]
        if max_age > 0.0 and self._lateness(ns * 1e-9, time.monotonic()) > max_age:
            self.late += 1  # no driver applies it: answering the backlog would only delay the fresh ones
            return
        new = self.live.take()  # a new delta/u_min starts a fresh quantizer at this step
        if new is not None:
            self.quantizer = new
        self._pub.publish(QUANTIZED.fill(self._out, self.quantizer(u), ns))
        self.steps += 1
        self.health.answered()

    @staticmethod
    def _read_command(msg):
        return COMMAND.read(msg, bound=TABLE_MAX)  # beyond the level table: no controller meant it

    def diagnostics(self) -> dict:
        q = self.quantizer
        return {"steps": self.steps, "late_not_answered": self.late, "delta": q.delta, "u_min": q.u_min,
                "output_changes_pitch": q.changes[0], "output_changes_yaw": q.changes[1]}


main = main_for(QuantizerNode)

if __name__ == "__main__":
    main()
