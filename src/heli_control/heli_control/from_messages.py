"""Rebuild a batch :class:`~heli_control.experiment.Trajectory` from the graph's messages.

Measurements, references, commands and quantized commands are joined on the
measurement stamp every command carries (heli_msgs_py.interface).
"""

from __future__ import annotations

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from heli_msgs_py.interface import COMMAND, QUANTIZED, read_joint_state

from .experiment import Scenario, Trajectory
from .irlc import IRLCParams

__all__ = ["trajectory_from_messages"]


def _decode(raw, typ):
    return [m if not isinstance(m, (bytes, bytearray)) else deserialize_message(m, typ) for m in raw]


def trajectory_from_messages(collected: dict, controller: str, scenario: Scenario,
                             kc=IRLCParams().kc) -> Trajectory:
    """``collected`` maps joint_states / reference / voltage_command / voltage_quantized to messages
    (objects or serialized bytes).  Only steps with all four are kept, in stamp order."""
    js = {}
    for m in _decode(collected["joint_states"], JointState):
        ns, pos, vel = read_joint_state(m)
        js[ns] = np.concatenate([pos, vel])
    ref = {}
    for m in _decode(collected["reference"], JointState):
        ns, pos, _ = read_joint_state(m)
        ref[ns] = pos
    cmd = {}
    for m in _decode(collected["voltage_command"], Float64MultiArray):
        v, ns = COMMAND.read(m)
        cmd[ns] = v
    quant = {}
    for m in _decode(collected["voltage_quantized"], Float64MultiArray):
        v, ns = QUANTIZED.read(m)
        quant[ns] = v
    stamps = sorted(set(js) & set(ref) & set(cmd) & set(quant))
    n = len(stamps)
    t = np.array(stamps, dtype=float) * 1e-9
    h = np.array([quant[s] for s in stamps]).reshape(n, 2)
    changes = tuple(int(np.count_nonzero(np.diff(h[:, i]))) + int(n > 0 and h[0, i] != 0.0) for i in range(2))
    return Trajectory(controller, scenario, tuple(kc), t,
                      np.array([js[s] for s in stamps]).reshape(n, 4),
                      np.array([ref[s] for s in stamps]).reshape(n, 2),
                      np.array([cmd[s] for s in stamps]).reshape(n, 2), h,
                      np.zeros((n, 1)), ("saturated",), np.zeros(n, dtype=np.int64), changes)
