"""heli_controller: runs the selected controller on every /heli/joint_states message.

Thin: the maths is in irlc.py / pd.py; this node validates messages, swaps in
live parameter snapshots at step boundaries and publishes command, reference
and internals (each carrying the answered measurement's stamp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from heli_msgs_py.health import Health
from heli_msgs_py.intra import LoopPublisher, loop_subscription
from heli_msgs_py.interface import (COMMAND, CONTROL_QOS, NODE_NAMES, TOPICS, ArrayLayout, InvalidMessage,
                                    fill_joint_state, make_joint_state, read_joint_state)
from heli_msgs_py.params import LiveParams, ParamSpec
from heli_msgs_py.runner import main_for
from heli_sim.model import PRESETS

from .controllers import BASELINE_OVERRIDES, CONTROLLERS, controller_from_params, internal_labels, make_params
from .irlc import CHOICES, PARAM_DOCS, READ_ONLY, IRLCParams, param_range
from .pd import PDParams
from .reference import SineReference

__all__ = ["ControllerNode", "controller_specs", "main"]


def controller_specs() -> list[ParamSpec]:
    """The node's parameter spec: the controller selection, the reference, and every IRLCParams field."""
    specs = [
        ParamSpec("controller", "irlc", "controller: irlc | annc | rlc | pd (switching resets learning)",
                  choices=CONTROLLERS),
        ParamSpec("preset", "paper", "nominal model L(x), B(x) the controller uses", choices=tuple(PRESETS),
                  read_only=True),
        ParamSpec("reference_amplitude", (math.pi / 9, math.pi / 12), "x_d amplitude [pitch, yaw], rad",
                  lo=0.0, hi=1.0, length=2),
        ParamSpec("reference_frequency", 1.0, "x_d frequency, rad/s", lo=0.0, hi=20.0),
        ParamSpec("reference_ramp", 0.0, "x_d ramp-in time, s (0: none)", lo=0.0, hi=60.0),
        ParamSpec("max_step_gap", 0.1, "a longer gap between measurements (a re-armed driver) restarts the "
                  "controller: fresh estimates, reference from t = 0, s", lo=0.001, hi=1e6),
    ]
    defaults = IRLCParams()
    for f in fields(IRLCParams):
        lo, hi = param_range(f.name)
        value = getattr(defaults, f.name)
        length = len(value) if isinstance(value, tuple) else None
        specs.append(ParamSpec(f.name, value, PARAM_DOCS[f.name], lo=lo, hi=hi, read_only=f.name in READ_ONLY,
                               choices=CHOICES.get(f.name, ()), length=length))
    return specs


@dataclass(frozen=True)
class Config:
    """One accepted parameter snapshot."""

    controller: str
    preset: str
    params: object  # IRLCParams or PDParams
    reference: SineReference
    max_step_gap_ns: int = 100_000_000


def build_config(v: dict) -> Config:
    """The snapshot for a full dict of parameter values (raises ValueError with a reason)."""
    name = v["controller"]
    cls = PDParams if name == "pd" else IRLCParams
    fixed = BASELINE_OVERRIDES.get(name, {})  # a baseline's structural switches are its definition
    params = make_params(name, **{f.name: v[f.name] for f in fields(cls) if f.name not in fixed})
    if name != "pd":  # cross-check the other IRLC fields too, so a later switch cannot fail
        IRLCParams(**{f.name: v[f.name] for f in fields(IRLCParams)}).validate()
    ref = SineReference(amplitude=tuple(v["reference_amplitude"]), frequency=v["reference_frequency"],
                        ramp=v["reference_ramp"])
    return Config(name, v["preset"], params, ref, int(v["max_step_gap"] * 1e9))


class ControllerNode(Node):
    def __init__(self, bus=None, **kwargs):
        super().__init__(NODE_NAMES["controller"], **kwargs)
        self.live = LiveParams(self, controller_specs(), build_config)
        self.health = Health(self)
        self._apply(self.live.snapshot, new_instance=True)
        self._last_ns: int | None = None
        self._t0_ns = 0  # stamp of the first measurement since the (re)start: the reference's t = 0
        self.restarts = 0
        self.steps = 0
        self.duplicates = 0
        self._z1_abs = (0.0, 0.0)

        self._cmd = COMMAND.make()
        self._ref = make_joint_state()
        sent = self.health.published
        self._pub_cmd = LoopPublisher(self, Float64MultiArray, TOPICS["voltage_command"], CONTROL_QOS, sent, bus)
        self._pub_ref = LoopPublisher(self, JointState, TOPICS["reference"], CONTROL_QOS, sent, bus)
        self._pub_state = LoopPublisher(self, Float64MultiArray, TOPICS["controller_state"], CONTROL_QOS, sent, bus)
        loop_subscription(self, JointState, TOPICS["joint_states"], self._on_joint_state, CONTROL_QOS, bus)
        self.health.periodic(1.0, self._diagnostics)

    def _apply(self, cfg: Config, new_instance: bool) -> None:
        if new_instance:
            self.ctrl = controller_from_params(cfg.controller, cfg.params, PRESETS[cfg.preset])
            self.state_layout = ArrayLayout(internal_labels(cfg.controller))
            self._state = self.state_layout.make()
        else:
            self.ctrl.set_params(cfg.params)
        self.cfg = cfg

    def _read(self, msg: JointState):
        ns, pos, vel = read_joint_state(msg)
        if self._last_ns is not None and ns < self._last_ns:
            raise InvalidMessage("stamp_backwards", f"stamp {ns} ns before the previous {self._last_ns} ns")
        return ns, pos, vel

    def _on_joint_state(self, msg: JointState) -> None:
        parsed = self.health.parse(TOPICS["joint_states"], self._read, msg)
        if parsed is None:
            return
        ns, pos, vel = parsed
        if ns == self._last_ns:  # a resent measurement: answer it again, learn nothing
            self.duplicates += 1
            self._pub_cmd.publish(self._cmd)
            self.health.answered()
            return
        new = self.live.take()  # parameter changes land here, between two steps
        if new is not None:
            self._apply(new, new_instance=new.controller != self.cfg.controller)
        if self._last_ns is not None and ns - self._last_ns > self.cfg.max_step_gap_ns:
            self.get_logger().warning(f"{(ns - self._last_ns) * 1e-9:.3f} s without measurements: controller "
                                      f"restarted (fresh estimates, reference from t = 0)")
            self._apply(self.cfg, new_instance=True)
            self._last_ns = None
            self.restarts += 1
        if self._last_ns is None:
            self._t0_ns = ns
        t = (ns - self._t0_ns) * 1e-9
        dt = 0.0 if self._last_ns is None else (ns - self._last_ns) * 1e-9
        self._last_ns = ns
        ref = self.cfg.reference(t)
        y = np.array([pos[0], pos[1], vel[0], vel[1]])
        u = self.ctrl.update(t, dt, y, ref)
        self.steps += 1
        self._pub_cmd.publish(COMMAND.fill(self._cmd, u, ns))
        self._pub_ref.publish(fill_joint_state(self._ref, ns, ref.xd, ref.xd_dot))
        internals = self.ctrl.internals()
        self._pub_state.publish(self.state_layout.fill(self._state, internals, ns))
        self._z1_abs = (abs(internals[0]), abs(internals[1]))
        self.health.answered()

    def _diagnostics(self) -> None:
        self.health.publish({"controller": self.cfg.controller, "steps": self.steps,
                             "duplicates": self.duplicates, "restarts": self.restarts, "abs_z1_pitch": self._z1_abs[0],
                             "abs_z1_yaw": self._z1_abs[1]})

    def on_shutdown(self) -> None:
        self._diagnostics()  # a final report with the final counts


main = main_for(ControllerNode)

if __name__ == "__main__":
    main()
