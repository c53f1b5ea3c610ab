"""heli_sim: the simulated plant as a node (the maths is in model.py).

Real time (``lockstep: false``): a wall-clock timer at ``rate_hz`` integrates one
RK4 step with the latest quantized command held (ZOH) and publishes the new
measurement; a step whose answer to the previous measurement had not arrived
is counted as stale.

Lockstep (``lockstep: true``): the node publishes /clock and the measurement,
then advances only when the quantized command answering that measurement has
arrived; the trajectory equals ``scripts/heli batch``'s.  A measurement left
unanswered for ``resend_timeout`` s of wall time is sent again (nodes answer a
repeated stamp without learning twice).  With ``wait_for_recorder`` (set by the
orchestrator when it records) the plant also stays within ``recorder_window`` s of
plant time of the last measurement the recorder reports written
(/heli/recorder/progress): a lockstep loop runs far faster than a recorder can write
(~10 000 steps/s composed), and would otherwise only fill the queues.

Both modes start once ``wait_for_subscribers`` nodes subscribe to the
measurements and a quantizer publishes commands, and stop after ``duration``
seconds of plant time (0: run until stopped).  Real time takes its first step
once the answer to x(0) has arrived: the loop's first messages are slow (10-30 ms
here) and would otherwise count as a burst of stale steps that says nothing
about the running loop.
"""

from __future__ import annotations

import math
import time

import numpy as np
from rclpy.clock import Clock, ClockType
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from heli_msgs_py.interface import (CONTROL_QOS, PROGRESS, QUANTIZED, TOPICS, fill_joint_state, make_joint_state,
                                    stamp_from_ns)
from heli_nodekit.exit_codes import Exit
from heli_nodekit.guard import expected_spec
from heli_nodekit.health import Window
from heli_nodekit.loop_node import LoopNode
from heli_nodekit.params import ParamSpec, declare
from heli_nodekit.runner import main_for

from .model import CASE_UNCERTAINTY, VOLTAGE_LIMIT, rk4_step
from .presets import make_plant, sensor_model, why_not
from .sensor import SENSORS, Sensor

__all__ = ["SimNode", "sim_specs", "main"]


def sim_specs() -> list[ParamSpec]:
    return [
        ParamSpec("rate_hz", 500.0, "plant step rate, Hz (step T = 1/rate_hz)", lo=1.0, hi=10000.0, read_only=True),
        ParamSpec("case", 2, "Section IV case: 1 (dL = -0.1 L) or 2 (dL = -0.6 L)",
                  choices=tuple(CASE_UNCERTAINTY), read_only=True),
        ParamSpec("preset", "paper", "plant parameter preset: paper, aero2 or a preset file's path (heli_sim.presets)",
                  validate=why_not, read_only=True),
        ParamSpec("sensor", "", "what the measurement is: ideal (the exact state) or aero2 (the rig's encoders and "
                  "software tachometer, heli_sim.sensor); empty: the preset's", choices=("", *SENSORS),
                  read_only=True),
        ParamSpec("disturbance_amplitude", -1.0, "amplitude of (49), rad/s^2 (negative: the preset's default)",
                  lo=-1.0, hi=100.0, read_only=True),
        ParamSpec("lockstep", False, "advance only when the command for the current step has arrived",
                  read_only=True),
        ParamSpec("duration", 0.0, "stop after this much plant time, s (0: never)", lo=0.0, hi=1e6,
                  read_only=True),
        ParamSpec("wait_for_subscribers", 1, "start once this many nodes subscribe to the measurements",
                  lo=0, hi=100, read_only=True),
        ParamSpec("resend_timeout", 0.5, "resend an unanswered measurement after this wall time (lockstep; real "
                  "time: the first one), s",
                  lo=0.01, hi=60.0, read_only=True),
        ParamSpec("wait_for_recorder", False, "lockstep: stay within recorder_window of the last measurement the "
                  "recorder reports written", read_only=True),
        ParamSpec("recorder_window", 1.0, "lockstep with wait_for_recorder: plant seconds the plant may run ahead "
                  "of the recording", lo=0.01, hi=60.0, read_only=True),
        expected_spec(),
    ]


class SimNode(LoopNode):
    """The plant: integrates the model over each period with the held quantized command and publishes the
    measurement (lockstep: when the command for the last one came; real time: on its timer)."""

    def __init__(self, bus=None, **kwargs):
        super().__init__("sim", bus, **kwargs)
        p = declare(self, sim_specs())
        amp = p["disturbance_amplitude"]
        self.plant = make_plant(p["preset"], p["case"], None if amp < 0 else amp)
        self.period_ns = int(round(1e9 / p["rate_hz"]))
        self.T = self.period_ns * 1e-9
        self.lockstep = p["lockstep"]
        self.duration = p["duration"]
        self.wait_for = p["wait_for_subscribers"]
        self.resend_timeout = p["resend_timeout"]
        self._window_ns = int(p["recorder_window"] * 1e9) if self.lockstep and p["wait_for_recorder"] else None
        self._recorded_ns = -1  # the last measurement the recorder reports written
        self._held = False  # lockstep: the answer arrived, the step waits for the recorder
        self.recorder_waits = 0
        self._held_since = 0.0
        self.recorder_wait_s = 0.0
        self.watch_publishers(p["expected_publishers"])

        self.k = -1  # step index of the published measurement; -1: not started
        self.x = np.zeros(4)  # x(0) = 0 (Section IV)
        self.sensor = Sensor(sensor_model(p["sensor"], p["preset"]))
        self.y = self.sensor.measure(0.0, self.x)  # what is published of x: measured once per step
        self.h = np.zeros(2)  # quantized command held (ZOH)
        self.h_ns = -1  # stamp the held command answered
        self.fresh = 0
        self.stale = 0
        self.resends = 0
        self.unexpected = 0
        self.finished = False
        self.exit_code = 0
        self._periods = Window()  # the last 10 s at 500 Hz
        self._latency = Window()  # measurement published -> its command arrived, s
        self._last_tick = None
        self._sent_at = 0.0
        self._started_wall = None
        self._finished_wall = None  # steps_per_s counts from the start to the last step

        self._js = make_joint_state()
        self._clock_msg = ClockMsg()
        self._pub_js = self.loop_publisher(JointState, "joint_states")
        self._pub_clock = self.loop_publisher(ClockMsg, "clock", intra=False) if self.lockstep else None
        self._sub = self.loop_subscription(Float64MultiArray, "voltage_quantized", self._on_command, CONTROL_QOS)
        if self._window_ns is not None:
            self.create_subscription(Float64MultiArray, TOPICS["recorder_progress"], self._on_progress, CONTROL_QOS)
        wall = Clock(clock_type=ClockType.STEADY_TIME)  # the plant is the time source: never sim time
        if self.lockstep:
            self.create_timer(0.05, self._lockstep_watchdog, clock=wall)
        else:
            self.create_timer(self.T, self._tick, clock=wall)
        self.report_every(1.0, clock=wall, in_slack=True)

    # -- both modes ---------------------------------------------------------------------
    def _ready(self) -> bool:
        if self._pub_js.get_subscription_count() < self.wait_for or self._sub.get_publisher_count() < 1:
            return False
        # and every reader the graph knows on all the plant's topics has matched them (MatchHold; docs/
        # design-notes.md "First messages and matching")
        return self.ready()

    def _publish(self) -> None:
        ns = self.k * self.period_ns
        if self._pub_clock is not None:  # first: the recorder stamps the measurement with its time
            stamp_from_ns(ns, self._clock_msg.clock)
            self._pub_clock.publish(self._clock_msg)
        self._sent_at = time.monotonic()
        self._pub_js.publish(fill_joint_state(self._js, ns, self.y[:2], self.y[2:]))

    def _advance(self) -> None:
        """Integrate [t_k, t_k+1] with the held command, then publish x_{k+1} (or finish)."""
        self.x = rk4_step(self.k * self.T, self.x, self.h, self.T, self.plant)
        self.k += 1
        if not math.isfinite(sum(self.x.tolist())):  # NaN or inf anywhere
            self.get_logger().error(f"plant state diverged at t = {self.k * self.T:.3f} s: {self.x}")
            self.finished, self.exit_code = True, Exit.DIVERGED
            return
        if self.duration > 0.0 and self.k * self.T >= self.duration - 1e-12:
            self.get_logger().info(f"finished {self.duration:g} s of plant time ({self.k} steps)")
            self.finished = True
            self._finished_wall = time.monotonic()
        self.y = self.sensor.measure(self.k * self.T, self.x)
        self._publish()

    def _start(self) -> bool:
        if self.k >= 0:
            return True
        if not self._ready():
            return False
        self.k = 0
        self._started_wall = time.monotonic()
        self.get_logger().info(f"starting ({'lockstep' if self.lockstep else 'real time'}, T = {self.T * 1e3:g} ms)")
        self._publish()
        return False  # the first step is integrated on the next tick / answer

    def _on_command(self, msg: Float64MultiArray) -> None:
        parsed = self.health.parse(TOPICS["voltage_quantized"], self._read_command, msg)
        if parsed is None:
            return
        h, ns = parsed
        current = self.k * self.period_ns
        if self.k < 0 or ns != current or ns == self.h_ns:
            self.unexpected += 1  # late, early or repeated: the held command stays
            return
        self.h, self.h_ns = h, ns
        self._latency.add(time.monotonic() - self._sent_at)
        if self.lockstep and not self.finished:
            self.fresh += 1
            self._advance_when_recorded()
        self.health.answered()  # real time: the next tick is most of a period away

    # -- lockstep and the recorder ----------------------------------------------------------
    def _advance_when_recorded(self) -> None:
        if self._window_ns is None or (self.k + 1) * self.period_ns - self._recorded_ns <= self._window_ns:
            self._advance()
            return
        self._held = True
        self.recorder_waits += 1
        self._held_since = time.monotonic()

    def _on_progress(self, msg: Float64MultiArray) -> None:
        parsed = self.health.parse(TOPICS["recorder_progress"], PROGRESS.read, msg)
        if parsed is None:
            return
        self._recorded_ns = max(self._recorded_ns, parsed[1])
        if self._held and (self.k + 1) * self.period_ns - self._recorded_ns <= self._window_ns:
            self._held = False
            self.recorder_wait_s += time.monotonic() - self._held_since
            self._advance()

    @staticmethod
    def _read_command(msg):
        return QUANTIZED.read(msg, bound=VOLTAGE_LIMIT)  # beyond the amplifiers' range: not a real command

    # -- real time ------------------------------------------------------------------------
    def _tick(self) -> None:
        now = time.monotonic()
        if self._last_tick is not None and self.k >= 0:  # the plant's periods, not the start-up wait's
            self._periods.add(now - self._last_tick)
        self._last_tick = now
        if self.finished or not self._start():
            return
        if self.k == 0 and self.h_ns != 0:  # waiting for the loop's first answer (module docstring)
            if now - self._sent_at > self.resend_timeout:
                self.resends += 1
                self._publish()
            return
        if self.h_ns == self.k * self.period_ns:
            self.fresh += 1
        else:
            self.stale += 1  # the answer to the previous measurement had not arrived: hold
        self._advance()

    # -- lockstep -------------------------------------------------------------------------
    def _lockstep_watchdog(self) -> None:
        if self.finished or not self._start() or self._held:  # held: answered, waiting for the recorder
            return
        if time.monotonic() - self._sent_at > self.resend_timeout:
            self.resends += 1
            self._publish()

    def diagnostics(self) -> dict:
        steps = max(self.k, 0)
        wall = (self._finished_wall or time.monotonic()) - self._started_wall if self._started_wall else 0.0
        values = {"sim_time": steps * self.T, "steps": steps, "steps_per_s": steps / wall if wall > 0 else 0.0,
                  "fresh": self.fresh, "stale": self.stale,
                  "stale_fraction": self.stale / max(self.fresh + self.stale, 1),
                  "resends": self.resends, "unexpected_commands": self.unexpected,
                  "mode": "lockstep" if self.lockstep else "realtime"}
        if self._window_ns is not None:
            values.update(recorder_waits=self.recorder_waits, recorder_wait_s=self.recorder_wait_s)
        values.update(self._periods.summary_ms("period", with_max=True))
        values.update(self._latency.summary_ms("latency"))
        return values


main = main_for(SimNode)

if __name__ == "__main__":
    main()
