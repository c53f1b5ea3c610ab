"""The live view's 3D channels (``heli_foxglove.scene`` on Foxglove's typed channels): fed from the measurements
the live node already reads, published at a capped rate, never on the loop's time.

:class:`ThreeD` keeps the newest CDR bytes of each input topic (the live node offers every message it takes) and,
at most ``pose_rate`` times a second, decodes only the newest measurement, reference and applied volts and sends
the transforms; the scene (the machine, its colours, the ghost, the bounds) at most ``scene_rate`` times a second.
Nothing is decoded per message, and nothing at all while no client watches a 3D channel.  A malformed or
non-finite input (a typo'd ``ros2 topic pub``) is not drawn and is counted (``rejected``).
"""

from __future__ import annotations

from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from heli_msgs_py.interface import QUANTIZED, TOPICS, InvalidMessage, read_joint_state

from .scene import SCENE_TOPIC, TRANSFORMS_TOPIC, Shown, scene, transforms

__all__ = ["ThreeD", "INPUTS"]

#: The topics the 3D scene is drawn from.
INPUTS = (TOPICS["joint_states"], TOPICS["reference"], TOPICS["voltage_quantized"])


class ThreeD:
    def __init__(self, pose_rate: float, scene_rate: float, warn: float):
        self.transforms_channel = FrameTransformsChannel(TRANSFORMS_TOPIC)
        self.scene_channel = SceneUpdateChannel(SCENE_TOPIC)
        self._pose_period, self._scene_period, self._warn = 1.0 / pose_rate, 1.0 / scene_rate, warn
        self._newest: dict[str, bytes] = {}
        self._pose_due = self._scene_due = 0.0
        self.shown = Shown()
        self.sent = self.scenes = self.rejected = 0
        self._largest_volts = 0.0

    def watched(self) -> bool:
        return self.transforms_channel.has_sinks() or self.scene_channel.has_sinks()

    def offer(self, topic: str, data: bytes) -> None:
        """A message the live node took: the newest of each input is kept (undecoded)."""
        if topic in INPUTS:
            self._newest[topic] = data

    def publish(self, now: float, log_time: int, facts) -> None:
        """Send what is due at ``now`` (monotonic s): the transforms if a new pose came, the scene on its
        period.  ``facts()``: (Kc, the voltage limit) when a scene is due (None: not known; the volts then scale
        to the largest seen)."""
        if now < self._pose_due or not self.watched():
            return
        if self._newest and self._decode():
            # a pose came (not only the volts: never an empty message, a CI run got one). The cap: the due time
            # advances a period per send (at most pose_rate a second on average, never two in one tick); after a
            # tick later than a period it restarts from now, so no burst follows a stall
            self._pose_due = max(self._pose_due + self._pose_period, now - self._pose_period)
            self.transforms_channel.log(transforms(self.shown), log_time=log_time)
            self.sent += 1
        if now >= self._scene_due:
            self._scene_due = max(self._scene_due + self._scene_period, now - self._scene_period)
            kc, voltage_limit = facts()
            self.shown.kc = kc
            self.shown.voltage_limit = voltage_limit or self._largest_volts or None
            self.scene_channel.log(scene(self.shown, self._warn, log_time), log_time=log_time)
            self.scenes += 1

    def _decode(self) -> bool:
        """Decode the newest inputs into ``shown``; True if a pose (measurement or reference) was among them."""
        newest, self._newest, posed = self._newest, {}, False
        for topic, data in newest.items():
            try:
                if topic == TOPICS["voltage_quantized"]:
                    volts, _ns = QUANTIZED.read(deserialize_message(data, Float64MultiArray))
                    self.shown.volts = volts
                    self._largest_volts = max(self._largest_volts, *map(abs, volts))
                    continue
                ns, (pitch, yaw), _rate = read_joint_state(deserialize_message(data, JointState))
            except (InvalidMessage, RuntimeError, ValueError, TypeError):  # malformed CDR raises from rclpy
                self.rejected += 1
                continue
            if topic == TOPICS["joint_states"]:
                self.shown.measured = (ns, pitch, yaw)
            else:
                self.shown.reference = (ns, pitch, yaw)
            posed = True
        return posed
