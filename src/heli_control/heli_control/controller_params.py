"""heli_controller's parameter spec: the controller selection, the reference, the loop's guards and every
IRLCParams field -- importable without the compiled controller (``heli param set`` checks a value with it in
well under a second, before any DDS)."""

from __future__ import annotations

import math
from dataclasses import fields

from heli_nodekit.guard import expected_spec, loop_reader_spec
from heli_nodekit.params import ParamSpec
from heli_sim.model import VOLTAGE_LIMIT
from heli_sim.presets import why_not

from . import CONTROLLERS
from .irlc_params import CHOICES, PARAM_DOCS, READ_ONLY, IRLCParams, param_range
from .pd import PDParams

PD = PDParams()

__all__ = ["controller_specs"]


def controller_specs() -> list[ParamSpec]:
    """The node's parameter spec: the controller selection, the reference, and every IRLCParams field."""
    specs = [
        ParamSpec("controller", "irlc", "controller: irlc | annc | rlc | pd (switching resets learning)",
                  choices=CONTROLLERS),
        ParamSpec("preset", "paper", "nominal model L(x), B(x) the controller uses: paper, aero2 or a preset file's "
                  "path (heli_sim.presets)", validate=why_not,
                  read_only=True),
        ParamSpec("reference_amplitude", (math.pi / 9, math.pi / 12), "x_d amplitude [pitch, yaw], rad",
                  lo=0.0, hi=1.0, length=2),
        ParamSpec("reference_frequency", 1.0, "x_d frequency, rad/s", lo=0.0, hi=20.0),
        ParamSpec("reference_ramp", 0.0, "x_d ramp-in time, s (0: none)", lo=0.0, hi=60.0),
        expected_spec(),
        loop_reader_spec(),
        ParamSpec("max_step_gap", 0.1, "a longer gap between measurements is a stall: the controller resumes "
                  "bumplessly (resume_ramp); a re-armed driver's stamps restart it (fresh estimates, reference "
                  "from t = 0), s", lo=0.001, hi=1e6),
        ParamSpec("max_resume_gap", 10.0, "a stall longer than this (a re-arm after a pause) restarts the "
                  "controller instead of resuming it, s", lo=0.001, hi=1e6),
        ParamSpec("resume_ramp", 2.0, "after a stall the reference starts from the measured pose and rate and "
                  "joins x_d where it paused over this long, s (0: at once; docs/algorithm.md \"After a stall\")",
                  lo=0.0, hi=60.0),
        ParamSpec("watch_quantizer", False, "hear the quantizer's answers: none for max_step_gap opens the loop "
                  "(nothing learned, the reference waits) -- real time; lockstep cannot stall so", read_only=True),
        ParamSpec("max_measurement_age", 0.0, "real time: a measurement arriving this much later than the "
                  "stream's best is a stale backlog, not answered, s (0: answer every one, as lockstep needs)",
                  lo=0.0, hi=10.0),
        ParamSpec("measurement_limits", (math.pi, math.pi, 50.0, 50.0), "measurements beyond these are rejected "
                  "(out_of_range) before anything else: |pitch|, |yaw| (rad), |pitch rate|, |yaw rate| (rad/s)",
                  lo=0.01, hi=1e3, length=4),
        ParamSpec("warm_start", "", "irlc/annc/rlc: start from this learned-state file (heli-learned/1; heli run "
                  "--warm-start BAG|FILE writes one from a bag), its networks' shape checked; \"\": from zero",
                  read_only=True),
        ParamSpec("learned_period", 1.0, "publish the learned state (/heli/controller/learned: weights, estimates) "
                  "this often, s of stamp time (a bag keeps it up to its last period)", lo=0.01, hi=3600.0),
        ParamSpec("excitation_amplitude", PD.excitation_amplitude, "pd: the identification signal's amplitude on "
                  "each rotor, V (0: none; heli run --excite; heli_control.loop_kernel.multisine)", lo=0.0,
                  hi=VOLTAGE_LIMIT),
        ParamSpec("excitation_band", PD.excitation_band, "pd: the identification signal's band [low, high], Hz",
                  lo=1e-3, hi=100.0, length=2),
    ]
    defaults = IRLCParams()
    for f in fields(IRLCParams):
        lo, hi = param_range(f.name)
        value = getattr(defaults, f.name)
        length = len(value) if isinstance(value, tuple) else None
        specs.append(ParamSpec(f.name, value, PARAM_DOCS[f.name], lo=lo, hi=hi, read_only=f.name in READ_ONLY,
                               choices=CHOICES.get(f.name, ()), length=length))
    return specs
