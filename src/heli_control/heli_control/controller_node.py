"""heli_controller: runs the selected controller on every /heli/joint_states message.

Thin: the maths is in irlc.py / pd.py; this node validates messages, swaps in
live parameter snapshots at step boundaries and publishes command, reference
and internals (each carrying the answered measurement's stamp); when a change
lands it says from which measurement on (/heli/controller/parameters_applied).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields

import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from heli_msgs_py.interface import (APPLIED, COMMAND, LOOP_READERS, LOOP_WRITER_QOS, QUANTIZED, TOPICS,
                                    ArrayLayout, InvalidMessage, fill_joint_state, make_joint_state, read_joint_state)
from heli_msgs_py.stamps import BELIEVED, REPEAT, SWITCHED, Lateness, StampGate
from heli_nodekit.loop_node import LoopNode
from heli_nodekit.runner import main_for
from heli_sim.presets import plant_params

from .controller_params import controller_specs
from .controllers import BASELINE_OVERRIDES, controller_from_params, internal_labels, make_params
from .irlc_params import IRLCParams
from .learned import load as load_learned
from .learned import to_message_data
from .pd import PDParams
from .reference import Rejoin, SineReference
from .rolling import RollingRms

__all__ = ["ControllerNode", "build_config", "Config", "main"]


@dataclass(frozen=True)
class Config:
    """One accepted parameter snapshot."""

    controller: str
    preset: str
    params: object  # IRLCParams or PDParams
    reference: SineReference
    max_step_gap_ns: int = 100_000_000
    limits: tuple[float, float, float, float] = (math.pi, math.pi, 50.0, 50.0)
    resume_ramp: float = 2.0
    max_age: float = 0.0
    max_resume_gap_ns: int = 10_000_000_000
    warm_start: object = None  # heli_control.learned.Learned, or None: from zero
    learned_period_ns: int = 1_000_000_000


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
    warm = None
    if v["warm_start"] and name != "pd":
        warm = load_learned(v["warm_start"])
        warm.check(params)  # a network of another shape: refused here, in one line
    return Config(name, v["preset"], params, ref, int(v["max_step_gap"] * 1e9), tuple(v["measurement_limits"]),
                  v["resume_ramp"], v["max_measurement_age"], int(v["max_resume_gap"] * 1e9), warm,
                  int(v["learned_period"] * 1e9))


class ControllerNode(LoopNode):
    """Reads the measurements, answers each with the controller's command (and publishes the reference and the
    controller's internals), stamped as the measurement it answers."""

    def __init__(self, bus=None, **kwargs):
        super().__init__("controller", bus, **kwargs)
        self.live_parameters(controller_specs(), build_config)
        self.watch_publishers(self.live.values["expected_publishers"])
        self._apply(self.live.snapshot, new_instance=True)
        self._last_ns: int | None = None
        self.gate = StampGate(self.cfg.max_step_gap_ns)
        self.lateness = Lateness()
        self._t0_ns = 0  # stamp of the first measurement since the (re)start: the reference's t = 0
        self._rejoin: Rejoin | None = None  # the way back to x_d after a stall
        self._lag = 0.0  # s the reference's time runs behind the stamps' (the stalls' pauses)
        self._ref_t = 0.0  # the reference's time at the last step
        self.restarts = 0
        self.resumes = 0  # stalls resumed from (a gap longer than max_step_gap)
        self.late = 0  # measurements not answered: a backlog older than max_measurement_age
        self._closed_ns: int | None = None  # the newest measurement stamp the quantizer's answers carried
        self.open_steps = 0  # steps while the loop was open (no quantized answer within max_step_gap)
        self._open = False  # the last step was open-loop
        self.steps = 0
        self.duplicates = 0
        self.nonfinite = 0  # steps whose command was not finite: 0 V sent, learned state kept
        self._rms = RollingRms(1.0)  # |z1| over the last second and since the last live change: a retune's effect
        self._change = ("", math.nan, (math.nan, math.nan))  # the last change applied: text, step time, rms before

        self._cmd = COMMAND.make()
        self._ref = make_joint_state()
        self._pub_cmd = self.loop_publisher(Float64MultiArray, "voltage_command")
        self._pub_ref = self.loop_publisher(JointState, "reference")
        self._pub_state = self.loop_publisher(Float64MultiArray, "controller_state")
        self._applied = APPLIED.make()
        self._pub_applied = self.create_publisher(Float64MultiArray, TOPICS["parameters_applied"], LOOP_WRITER_QOS)
        self._pub_learned = self.create_publisher(Float64MultiArray, TOPICS["controller_learned"], LOOP_WRITER_QOS)
        self._learned_ns: int | None = None  # the stamp the learned state was last published at
        reader = LOOP_READERS[self.live.values["loop_reader"]]
        self.loop_subscription(JointState, "joint_states", self._on_joint_state, reader)
        if self.live.values["watch_quantizer"]:  # which measurements the quantizer answered (a stall opens the loop)
            self.loop_subscription(Float64MultiArray, "voltage_quantized", self._on_quantized, reader)
        self.report_every(1.0)

    def _apply(self, cfg: Config, new_instance: bool) -> None:
        if new_instance:
            self.ctrl = controller_from_params(cfg.controller, cfg.params, plant_params(cfg.preset))
            if cfg.warm_start is not None:  # a restart starts from it again: it is where learning starts here
                self.ctrl.warm_start(cfg.warm_start)
            self.state_layout = ArrayLayout(internal_labels(cfg.controller))
            self._state = self.state_layout.make()
        else:
            self.ctrl.set_params(cfg.params)
        self.cfg = cfg

    def _read(self, msg: JointState):
        """The measurement, if it is one: in range (before any stamp bookkeeping), then a stamp the
        gate believes (heli_msgs_py.stamps: one stray message costs at most itself)."""
        ns, pos, vel = read_joint_state(msg)
        lim = self.cfg.limits
        if abs(pos[0]) > lim[0] or abs(pos[1]) > lim[1] or abs(vel[0]) > lim[2] or abs(vel[1]) > lim[3]:
            raise InvalidMessage("out_of_range", f"{list(pos)} rad, {list(vel)} rad/s beyond measurement_limits "
                                                 f"{list(lim)}")
        now = time.monotonic()
        verdict = self.gate.classify(ns, now)
        if verdict not in (BELIEVED, REPEAT, SWITCHED):
            raise InvalidMessage("stamp_unconfirmed", f"stamp {ns} ns does not continue the measurements "
                                                      f"(last {self.gate.last_ns} ns): not believed on its own")
        late = self.lateness(ns * 1e-9, now) if verdict == BELIEVED else 0.0
        return ns, pos, vel, verdict, late

    def _on_quantized(self, msg: Float64MultiArray) -> None:
        """Which measurement the quantizer answered last; an answer ahead of the measurements this node
        answered (a stray, or the old stream's after a restart) closes nothing."""
        ns = self.health.parse(TOPICS["voltage_quantized"], self._answer_stamp, msg)
        if ns is not None and self._last_ns is not None and ns <= self._last_ns and (
                self._closed_ns is None or ns > self._closed_ns):
            self._closed_ns = ns

    @staticmethod
    def _answer_stamp(msg: Float64MultiArray) -> int:
        return QUANTIZED.read(msg)[1]

    def _loop_open(self, ns: int) -> bool:
        """No quantized answer for the measurements of the last max_step_gap (the quantizer or its link stalled):
        the commands reach nobody, so nothing is learned and the reference waits (every step is a resume)."""
        return self._closed_ns is not None and ns - self._closed_ns > self.cfg.max_step_gap_ns

    def _on_joint_state(self, msg: JointState) -> None:
        parsed = self.take("joint_states", self._read, msg)
        if parsed is None:
            return
        ns, pos, vel, verdict, late = parsed
        if 0.0 < self.cfg.max_age < late:  # a backlog after this node stalled: its answer is worth nothing
            self.late += 1
            return
        if verdict == REPEAT:  # a resent measurement: answer it again, learn nothing
            self.duplicates += 1
            self._pub_cmd.publish(self._cmd)
            self.health.answered()
            return
        new = self.live.take()  # parameter changes land here, between two steps
        if new is not None:
            self._apply(new, new_instance=new.controller != self.cfg.controller)
            self.gate.max_gap_ns = self.cfg.max_step_gap_ns
            self._pub_applied.publish(APPLIED.fill(self._applied, [self.live.accepted], ns))
            self.health.published[TOPICS["parameters_applied"]] += 1
            changed = self.live.last_changed.items()
            text = ", ".join(f"{k} = {list(v) if isinstance(v, tuple) else v}" for k, v in changed)
            self._change = (text, (ns - self._t0_ns) * 1e-9, self._rms.rms())
            self._rms.mark()
        if verdict == SWITCHED and (self.gate.jumped < 0 or self.gate.jumped > self.cfg.max_step_gap_ns):
            self._restart(f"the measurements' stamps moved by {self.gate.jumped * 1e-9:+.3f} s (a re-armed driver "
                          f"or a restarted plant)")
        elif verdict == SWITCHED:
            self._last_ns = self.gate.switched_from
        elif self._last_ns is not None and ns - self._last_ns > self.cfg.max_resume_gap_ns:
            self._restart(f"{(ns - self._last_ns) * 1e-9:.3f} s without measurements (more than max_resume_gap)")
        if self._last_ns is None:
            self._t0_ns = ns
            if self.restarts:  # from the body's state into the trajectory from t = 0 (not at the first start)
                self._ref_t = 0.0
                self._resume(0.0, "", pos, vel, quiet=True)
        t = (ns - self._t0_ns) * 1e-9
        dt = 0.0 if self._last_ns is None else (ns - self._last_ns) * 1e-9
        self._last_ns = ns
        was_open, self._open = self._open, False
        if dt * 1e9 > self.cfg.max_step_gap_ns:  # a stall (this node, the driver or the link): resume bumplessly
            self._resume(t, f"no measurement for {dt:.3f} s", pos, vel)
            dt = 0.0  # nothing integrated across the gap: the filters restart from this measurement
        elif self._loop_open(ns):  # the commands go nowhere: the reference is the body's state, nothing learned
            self._resume(t, f"no quantized answer for {(ns - self._closed_ns) * 1e-9:.3f} s", pos, vel,
                         quiet=was_open)
            self._open = True
            self.open_steps += 1
            dt = 0.0
        ref = self._reference(t)
        y = np.array([pos[0], pos[1], vel[0], vel[1]])
        u = self.ctrl.update(t, dt, y, ref)
        if not (math.isfinite(u[0]) and math.isfinite(u[1])):  # never publish it: 0 V, the plant's safe input
            u = np.zeros(2)
            self.nonfinite += 1
        self.steps += 1
        self._pub_cmd.publish(COMMAND.fill(self._cmd, u, ns))
        self._pub_ref.publish(fill_joint_state(self._ref, ns, ref.xd, ref.xd_dot))
        internals = self.ctrl.internals()
        self._pub_state.publish(self.state_layout.fill(self._state, internals, ns))
        self._rms.add(t, internals[0], internals[1])
        self.health.answered()
        if self.cfg.controller != "pd" and (self._learned_ns is None
                                            or ns - self._learned_ns >= self.cfg.learned_period_ns):
            self._publish_learned(ns)

    def _publish_learned(self, ns: int) -> None:
        """The learned state after the step of ``ns`` (heli_control.learned's message)."""
        c = self.ctrl
        data = to_message_data(c.kappa, c.zeta, c.Wc, c.Wa) + list(map(float, divmod(int(ns), 1_000_000_000)))
        self._pub_learned.publish(Float64MultiArray(data=data))
        self.health.published[TOPICS["controller_learned"]] += 1
        self._learned_ns = ns

    def _reference(self, t: float):
        """x_d at step time ``t``: on the way back after a stall (Rejoin), else the trajectory behind by the
        stalls' pauses."""
        if self._rejoin is not None:
            ref = self._rejoin(t, self.cfg.reference)
            self._ref_t = self._rejoin.tau(t)
            if self._rejoin.done(t):
                self._lag, self._rejoin = self._rejoin.lag, None
            return ref
        self._ref_t = t - self._lag
        return self.cfg.reference(self._ref_t)

    def _restart(self, why: str) -> None:
        """A fresh controller (fresh estimates and weights) with the reference from t = 0, rejoined from the
        measured pose (the next step)."""
        self.get_logger().warning(f"{why}: controller restarted (fresh estimates, the reference from t = 0 "
                                  f"from the measured pose)")
        self._apply(self.cfg, new_instance=True)
        self._last_ns = self._closed_ns = None
        self._rejoin, self._lag = None, 0.0
        self.lateness.reset()
        self.restarts += 1

    def _resume(self, t: float, why: str, pos, vel, quiet: bool = False) -> None:
        """After a stall (``why``): the learned weights and estimates are kept (the plant they describe did not
        change), and the reference resumes from where it paused, from the measured pose and rate
        (reference.Rejoin).  ``quiet``: the same open loop as the last step (logged and counted once)."""
        ramp = self.cfg.resume_ramp
        tau0 = self._ref_t
        xd = self.cfg.reference(tau0).xd
        self._rejoin = Rejoin(t, tau0, (float(pos[0] - xd[0]), float(pos[1] - xd[1])), ramp,
                              (float(vel[0]), float(vel[1])))
        if quiet:
            return
        self.resumes += 1
        self.get_logger().warning(f"{why} (a stall): resuming at t = {t:.3f} s, learned weights kept, filters "
                                  f"restarted, the reference from x_d({tau0:.3f} s) over {ramp:g} s")

    def diagnostics(self) -> dict:
        nonfinite = self.nonfinite + getattr(self.ctrl, "nonfinite", 0)  # the node's and the core's
        return {"controller": self.cfg.controller, "steps": self.steps, "duplicates": self.duplicates,
                "restarts": self.restarts, "resumes": self.resumes, "late_not_answered": self.late,
                "open_loop_steps": self.open_steps, "nonfinite_steps": nonfinite,
                **self._tracking()}

    def _tracking(self) -> dict:
        """rms |z1| over the last second, and around the last live change (heli run's status line)."""
        g = lambda v: "-" if math.isnan(v) else f"{v:.3g}"  # noqa: E731  (nothing to average yet: "-")
        (p, y), (sp, sy) = self._rms.rms(), self._rms.since()
        text, t, (bp, by) = self._change
        out = {"rms_z1_pitch_1s": g(p), "rms_z1_yaw_1s": g(y), "changes_applied": self.live.accepted}
        if text:
            out.update(last_change=text, last_change_t=f"{t:.2f}", rms_z1_before_change=f"{g(bp)} / {g(by)}",
                       rms_z1_since_change=f"{g(sp)} / {g(sy)}")
        return out


main = main_for(ControllerNode)

if __name__ == "__main__":
    main()
