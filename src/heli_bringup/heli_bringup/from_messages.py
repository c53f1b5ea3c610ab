"""Rebuild a batch :class:`heli_control.experiment.Trajectory` from the graph's messages or a bag.

Measurements, references, commands, quantized commands and controller internals
are joined on the measurement stamp every command carries (heli_msgs_py.interface).
The scenario (case, preset, rates, gains, reference, quantizer) comes from the
parameter snapshot the recorder stores in the bag (heli_bag.storage).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from heli_bag.counts import counts_of_bag
from heli_bag.storage import BagError, iter_messages, read_parameters
from heli_control.experiment import Scenario, Trajectory
from heli_control.irlc import IRLCParams
from heli_control.quantizer import DELTA, MODE, U_MIN
from heli_control.reference import SineReference
from heli_msgs_py.interface import COMMAND, QUANTIZED, TOPICS, ArrayLayout, InvalidMessage, read_joint_state
from heli_nodekit.counts import missing

__all__ = ["trajectory_from_messages", "messages_from_bag", "answered_steps", "scenario_from_parameters",
           "trajectory_from_bag",
           "read_run", "RecordedRun", "find_gaps", "LOOP_KEYS",
           "loop_stamps", "last_diagnostics"]

#: The topics a trajectory is made of (keys of heli_msgs_py.interface.TOPICS).
LOOP_KEYS = ("joint_states", "reference", "voltage_command", "voltage_quantized", "controller_state")


def _decode(raw, typ):
    try:
        return [m if not isinstance(m, (bytes, bytearray)) else deserialize_message(m, typ) for m in raw]
    except RuntimeError as e:  # rclpy's RMWError: bytes that are not a typ (a bag from another graph or tool)
        raise BagError(f"a recorded message is not a {typ.__name__}: {e}") from None


def _internals(msgs) -> tuple[dict[int, np.ndarray], tuple[str, ...]]:
    """controller_state by stamp, and its labels (from the message layout; the last label set wins)."""
    out, labels = {}, ()
    for m in msgs:
        names = tuple(m.layout.dim[0].label.split(",")[:-2]) if m.layout.dim else ()
        if names != labels:
            out.clear()  # a live controller switch changes the layout: keep the last one's samples
            labels = names
        values, ns = ArrayLayout(names).read(m)
        out[ns] = values
    return out, labels


def trajectory_from_messages(collected: dict, controller: str, scenario: Scenario,
                             kc=IRLCParams().kc) -> Trajectory:
    """``collected`` maps joint_states / reference / voltage_command / voltage_quantized (and optionally
    controller_state) to messages (objects or serialized bytes).  Only steps with all four are kept, in
    stamp order; internals are NaN where no controller_state answered that step."""
    return _read(collected, controller, scenario, kc)[0]


def _read(collected, controller, scenario, kc) -> tuple[Trajectory, dict[str, set[int]]]:
    try:
        return _trajectory(collected, controller, scenario, kc)
    except InvalidMessage as e:
        raise BagError(f"a recorded loop message is not one this graph writes: {e}") from None


def _by_stamp(collected) -> tuple[dict, dict, dict, dict, dict, tuple[str, ...]]:
    """The loop messages by stamp: measurements [q, q_dot], references x_d, commands u, quantized H, the
    controller's internals, and their labels."""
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
    state, labels = _internals(_decode(collected.get("controller_state", []), Float64MultiArray))
    return js, ref, cmd, quant, state, labels


def answered_steps(bag) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """Every step the controller answered, in stamp order: ``(stamps ns, measurements, commands u,
    references x_d by stamp)`` -- the measurements with a voltage_command, whether or not the quantizer
    then answered (in real time a loaded quantizer drops commands; the controller learned from those
    steps all the same, and a trajectory keeps only the steps with every message)."""
    try:
        js, ref, cmd, _quant, _state, _labels = _by_stamp(messages_from_bag(bag))
    except InvalidMessage as e:
        raise BagError(f"a recorded loop message is not one this graph writes: {e}") from None
    stamps = sorted(set(js) & set(cmd))
    n = len(stamps)
    return (np.array(stamps, dtype=np.int64), np.array([js[s] for s in stamps]).reshape(n, 4),
            np.array([cmd[s] for s in stamps]).reshape(n, 2), ref)


def applied_steps(bag) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every measured step and the voltage the plant held over it: ``(t s, measurements, H)``, H the quantized
    command answering the step, or where none did (dropped on a loaded host, or recorded lost) the previous one,
    as a plant holds it (heli identify: the plant's input at every step; a command that came late is taken as
    applied on its own step, the driver's stale count says how often that was wrong)."""
    try:
        js, _ref, _cmd, quant, _state, _labels = _by_stamp(messages_from_bag(bag))
    except InvalidMessage as e:
        raise BagError(f"a recorded loop message is not one this graph writes: {e}") from None
    stamps = sorted(js)
    h, last = np.zeros((len(stamps), 2)), np.zeros(2)
    for i, s in enumerate(stamps):
        last = quant.get(s, last)
        h[i] = last
    return np.array(stamps, dtype=float) * 1e-9, np.array([js[s] for s in stamps]).reshape(len(stamps), 4), h


def loop_stamps(bag) -> dict[str, np.ndarray]:
    """The stamps each loop topic of a bag carries (ns, sorted), by TOPICS key: who answered which step."""
    try:
        js, ref, cmd, quant, state, _labels = _by_stamp(messages_from_bag(bag))
    except InvalidMessage as e:
        raise BagError(f"a recorded loop message is not one this graph writes: {e}") from None
    keys = ("joint_states", "reference", "voltage_command", "voltage_quantized", "controller_state")
    return {k: np.array(sorted(v), dtype=np.int64) for k, v in zip(keys, (js, ref, cmd, quant, state))}


def _trajectory(collected, controller, scenario, kc) -> tuple[Trajectory, dict[str, set[int]]]:
    js, ref, cmd, quant, state, labels = _by_stamp(collected)
    stamps = sorted(set(js) & set(ref) & set(cmd) & set(quant))
    n = len(stamps)
    t = np.array(stamps, dtype=float) * 1e-9
    h = np.array([quant[s] for s in stamps]).reshape(n, 2)
    changes = tuple(int(np.count_nonzero(np.diff(h[:, i]))) + int(n > 0 and h[0, i] != 0.0) for i in range(2))
    if not labels:
        labels = ("saturated",)
    internals = np.array([state.get(s, np.full(len(labels), np.nan)) for s in stamps]).reshape(n, len(labels))
    tr = Trajectory(controller, scenario, tuple(kc), t,
                    np.array([js[s] for s in stamps]).reshape(n, 4),
                    np.array([ref[s] for s in stamps]).reshape(n, 2),
                    np.array([cmd[s] for s in stamps]).reshape(n, 2), h,
                    internals, labels, np.zeros(n, dtype=np.int64), changes)
    seen = {"joint_states": set(js), "reference": set(ref), "voltage_command": set(cmd),
            "voltage_quantized": set(quant), "controller_state": set(state)}
    return tr, {k: v for k, v in seen.items() if k in collected}


def messages_from_bag(bag) -> dict[str, list[bytes]]:
    """The loop's serialized messages from a bag, by TOPICS key, in log-time order."""
    keys = {TOPICS[k]: k for k in LOOP_KEYS}
    out: dict[str, list[bytes]] = {k: [] for k in LOOP_KEYS}
    for topic, _log, _pub, data in iter_messages(bag, list(keys)):
        out[keys[topic]].append(data)
    return out


def scenario_from_parameters(params: dict[str, dict]) -> tuple[str, Scenario, tuple[float, float]]:
    """``(controller, scenario, kc)`` from the nodes' recorded parameters (the plant is heli_sim or
    heli_driver; a driver bag has no case, so the paper's case 2 uncertainty is assumed for the scenario)."""
    plant = params.get("heli_sim") or params.get("heli_driver")
    ctl = params.get("heli_controller")
    quant = params.get("heli_quantizer", {})
    if plant is None or ctl is None:
        raise ValueError(f"the bag has no parameter snapshot of the plant and the controller "
                         f"(have: {', '.join(sorted(params)) or 'none'})")
    amp = float(plant.get("disturbance_amplitude", -1.0))
    scenario = Scenario(
        case=int(plant.get("case", 2)), preset=str(plant.get("preset", ctl.get("preset", "paper"))),
        duration=float(plant.get("duration", 0.0)), period=1.0 / float(plant.get("rate_hz", 500.0)),
        voltage_limit=float(ctl["voltage_limit"]), delta=float(quant.get("delta", DELTA)),
        u_min=float(quant.get("u_min", U_MIN)), quantizer_mode=str(quant.get("mode", MODE)),
        disturbance_amplitude=None if amp < 0 else amp, sensor=str(plant.get("sensor", "")) or None,
        reference=SineReference(amplitude=tuple(ctl["reference_amplitude"]),
                                frequency=float(ctl["reference_frequency"]), ramp=float(ctl["reference_ramp"])))
    return str(ctl["controller"]), scenario, tuple(ctl["kc"])


def trajectory_from_bag(bag) -> Trajectory:
    """The run recorded in ``bag`` as a batch trajectory (scenario from its parameter snapshot)."""
    return read_run(bag).trajectory


@dataclass
class RecordedRun:
    """A bag's run: the trajectory, the nodes' parameters at the start, and what is missing."""

    trajectory: Trajectory
    parameters: dict[str, dict]
    gaps: list[str]  # messages lost to the recording (or not known not to be), one line per topic
    incomplete: list[str]  # steps whose messages were never published (real time: unanswered measurements)


def read_run(bag) -> RecordedRun:
    """The run recorded in ``bag`` with its gaps (:func:`find_gaps`)."""
    params = read_parameters(bag)
    controller, scenario, kc = scenario_from_parameters(params)
    tr, stamps = _read(messages_from_bag(bag), controller, scenario, kc)
    return RecordedRun(tr, params, *find_gaps(stamps, int(round(scenario.period * 1e9)), counts_of_bag(bag)))


def _ranges(stamps: list[int], period_ns: int, limit: int = 3) -> str:
    """Sorted missing stamps as plant-time ranges: ``t = 3.214-3.236 s, 5.000 s (+2 more)``."""
    runs, start, prev = [], stamps[0], stamps[0]
    for s in stamps[1:] + [None]:
        if s is not None and s - prev == period_ns:
            prev = s
            continue
        runs.append(f"{start * 1e-9:.3f} s" if start == prev else f"{start * 1e-9:.3f}-{prev * 1e-9:.3f} s")
        if s is not None:
            start = prev = s
    more = f" (+{len(runs) - limit} more)" if len(runs) > limit else ""
    return "t = " + ", ".join(runs[:limit]) + more


def find_gaps(stamps: dict[str, set[int]], period_ns: int,
              counts: dict[str, tuple[int, int]]) -> tuple[list[str], list[str]]:
    """What a trajectory lacks, as ``(gaps, incomplete)``.

    Per loop topic, the steps without a message between the first measurement and the last step every
    topic reached (a recording cut short shows in the counts).  Where the topic's publishers sent no more
    than the bag holds (``counts``: topic -> (published, recorded)), those messages never existed — a
    measurement the controller did not answer in real time (its keep-last reader dropped it, or it came
    too late), steps the plant did not publish (disarmed) — and the run is ``incomplete`` there, not
    gapped.  ``gaps``: every topic whose publishers sent more than the bag holds, and missing steps on a
    topic nobody's count covers (a bag without counts: loss cannot be ruled out)."""
    gaps, incomplete = [], []
    present = [v for v in stamps.values() if v]
    if present and stamps.get("joint_states"):
        first, last = min(stamps["joint_states"]), min(max(v) for v in present)
        grid = range(first, last + 1, period_ns)
        for key, seen in stamps.items():
            lacking = [s for s in grid if s not in seen]
            if not lacking:
                continue
            line = f"{TOPICS[key]}: {len(lacking)} of {len(grid)} steps missing, at {_ranges(lacking, period_ns)}"
            sent = counts.get(TOPICS[key])
            if sent is not None and sent[0] <= sent[1]:
                incomplete.append(line + " (never published: nothing was lost in the recording)")
            else:
                gaps.append(line)
    for topic, n in missing(counts).items():
        gaps.append(f"{topic}: the bag holds {counts[topic][1]} of the {counts[topic][0]} messages published")
    return gaps, incomplete


def last_diagnostics(bag) -> dict[str, dict[str, str]]:
    """Each node's last recorded /diagnostics status (its key-values by status name): what the nodes said
    of the run as it ended (the plant's stale_fraction, the controller's resumes, ...)."""
    from diagnostic_msgs.msg import DiagnosticArray

    out: dict[str, dict[str, str]] = {}
    for _topic, _log, _pub, data in iter_messages(bag, [TOPICS["diagnostics"]]):
        for s in _decode([data], DiagnosticArray)[0].status:
            out[s.name] = {kv.key: kv.value for kv in s.values}
    return out


#: A recorded lifecycle transition (the transition state it left -> the primary state it reached) in words.
TRANSITION_WORDS = {("configuring", "inactive"): "configured", ("configuring", "unconfigured"): "configure failed",
                    ("activating", "active"): "armed", ("activating", "inactive"): "activation refused",
                    ("deactivating", "inactive"): "disarmed", ("cleaningup", "unconfigured"): "cleaned up",
                    ("shuttingdown", "finalized"): "shut down",
                    ("errorprocessing", "unconfigured"): "error processing (board closed)"}


def lifecycle_events(bag) -> list[tuple[float, str]]:
    """The driver's lifecycle as the bag holds it (/heli_driver/transition_event): ``(t, what)`` per primary
    state reached, t in s of log time from the first measurement (the run's t = 0; before it: negative)."""
    from lifecycle_msgs.msg import TransitionEvent

    first = next((log for _t, log, _p, _d in iter_messages(bag, [TOPICS["joint_states"]])), None)
    out = []
    for _topic, log, _pub, data in iter_messages(bag, [TOPICS["driver_transitions"]]):
        e = _decode([data], TransitionEvent)[0]
        what = TRANSITION_WORDS.get((e.start_state.label, e.goal_state.label))
        if what is not None:
            out.append(((log - (first if first is not None else log)) * 1e-9, what))
    return out
