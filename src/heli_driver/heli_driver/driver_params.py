"""The driver's parameters (its ``ParamSpec`` list, the safety limits they make) and the words a command-loss
trip adds about where the commands come from: what ``heli_driver.driver_node`` and the orchestrator share."""

from __future__ import annotations

from heli_msgs_py.interface import NODE_NAMES
from heli_nodekit.guard import expected_spec, loop_reader_spec
from heli_nodekit.params import ParamSpec
from heli_sim.presets import why_not

from . import safety
from .emulated_hil import FAULTS, parse_hand_script

__all__ = ["driver_specs", "limits_of", "command_source", "INITIAL_STATES"]

#: ``initial_state``: where the node's lifecycle goes at start (the orchestrator starts it unconfigured and drives
#: it through the standard services, as a lifecycle manager would).
INITIAL_STATES = ("unconfigured", "inactive", "active")


def driver_specs() -> list[ParamSpec]:
    d = safety.SafetyLimits()
    return [
        ParamSpec("initial_state", "inactive", "the lifecycle state the node goes to at start: unconfigured (the "
                  "board closed), inactive (the board open, 0 V, amplifiers off; an open that fails ends the node) or "
                  "active (armed); after that `ros2 lifecycle set heli_driver ...` / heli arm | disarm",
                  choices=INITIAL_STATES, read_only=True),
        ParamSpec("board", "quanser", "quanser: the real Aero 2 (Quanser HIL SDK); emulated: heli_sim's model",
                  choices=("quanser", "emulated"), read_only=True),
        ParamSpec("board_identifier", "0", "HIL board identifier (\"0\" = the first Aero 2)", read_only=True),
        ParamSpec("rate_hz", 500.0, "board sampling rate = loop rate, Hz", lo=50.0, hi=2000.0, read_only=True),
        ParamSpec("hil_watchdog_timeout", 0.1, "HIL watchdog: outputs off if not reloaded within this, s",
                  lo=0.01, hi=1.0, read_only=True),
        ParamSpec("voltage_limit", d.voltage_limit, "clamp on each motor voltage, V (18 V recommended)", lo=0.1,
                  hi=safety.MAX_VOLTAGE),
        ParamSpec("command_timeout", d.command_timeout, "no fresh command for this long: the controlled stop "
                  "(brake_time), then 0 V, s", lo=0.002, hi=safety.MAX_COMMAND_TIMEOUT),
        ParamSpec("brake_time", d.brake_time, "the command watchdog's controlled stop: brake the body's motion for "
                  "this long after the last fresh command, then 0 V, s (0: 0 V at once)", lo=0.0,
                  hi=safety.MAX_BRAKE_TIME),
        ParamSpec("brake_gain", d.brake_gain, "the controlled stop's deceleration per rad/s of motion, 1/s",
                  lo=0.1, hi=100.0),
        ParamSpec("brake_deadband", d.brake_deadband, "motion the controlled stop leaves alone, rad/s", lo=0.0,
                  hi=1.0),
        ParamSpec("brake_model", d.brake_model, "the preset whose nominal B turns the braking deceleration into "
                  "volts: paper, aero2 or a preset file's path", validate=why_not),
        ParamSpec("command_loss_trip", d.command_loss_trip, "trip (latched) when commands that were flowing since "
                  "arming stop for this long, s (0: never, the watchdog's 0 V holds until they resume; a graph split "
                  "across hosts, run --only, sets 0.2)", lo=0.0, hi=safety.MAX_COMMAND_LOSS),
        ParamSpec("pitch_limit", d.pitch_limit, "trip when |pitch| exceeds this, rad", lo=0.01, hi=1.2),
        ParamSpec("yaw_limit", d.yaw_limit, "trip when |yaw| exceeds this, rad", lo=0.01, hi=3.2),
        ParamSpec("current_limit", d.current_limit, "trip when a motor current exceeds this, A", lo=0.05, hi=2.0),
        ParamSpec("stuck_volts", d.stuck_volts, "encoder check: trip if frozen under more than this, V", lo=0.5,
                  hi=safety.MAX_VOLTAGE),
        ParamSpec("stuck_time", d.stuck_time, "encoder check: for this long, s", lo=0.05, hi=10.0),
        ParamSpec("command_wait", 0.0015, "wait for the command answering a measurement until this long after "
                  "its sample, s (keep below the period: the rest of the loop needs ~0.3 ms)", lo=0.0, hi=0.01),
        ParamSpec("velocity_source", "tachometer", "tachometer (board channels 14002/14003) or difference "
                  "(encoder differences, 10 ms low-pass)", choices=("tachometer", "difference"), read_only=True),
        ParamSpec("duration", 0.0, "stop after this much armed time, s (0: never)", lo=0.0, hi=1e6, read_only=True),
        ParamSpec("wait_for_reset", False, "with a duration: a trip does not end the run (it waits for reset and "
                  "re-arming); without one a trip never ends it", read_only=True),
        ParamSpec("lock_memory", False, "lock the driver's memory (mlockall): no page fault in the loop",
                  read_only=True),
        ParamSpec("cpu_affinity", (-1,), "CPUs the board loop thread may run on (-1: any)", lo=-1, hi=1023,
                  read_only=True),
        ParamSpec("realtime_priority", 0, "SCHED_FIFO priority of the board loop thread (0: normal scheduling)",
                  lo=0, hi=99, read_only=True),
        ParamSpec("wait_for_subscribers", 1, "publish once this many nodes subscribe to the measurements",
                  lo=0, hi=100, read_only=True),
        ParamSpec("emulated_case", 2, "emulated board: Section IV uncertainty case", choices=(1, 2), read_only=True),
        ParamSpec("emulated_preset", "aero2", "emulated board: the plant's preset (aero2, paper or a preset file's "
                  "path: a lab's identified rig)", validate=why_not, read_only=True),
        ParamSpec("emulated_fault", "", "emulated board: injected fault", choices=FAULTS, read_only=True),
        ParamSpec("emulated_fault_after", 0.0, "emulated board: fault starts this long after the amplifiers are "
                  "first enabled (armed), s", lo=0.0,
                  hi=1e6, read_only=True),
        ParamSpec("emulated_trace", "", "emulated board: append every output change to this file (JSON lines)",
                  read_only=True),
        ParamSpec("emulated_disturbance", -1.0, "emulated board: the disturbance's amplitude, rad/s^2 (negative: "
                  "the aero2 preset's)", lo=-1.0, hi=10.0, read_only=True),
        ParamSpec("emulated_hand", "", "emulated board: a person's hand on the body, T=PITCH,YAW;T=release;... "
                  "(s from open, rad): rehearses checking the encoders by hand", read_only=True,
                  validate=_hand_script_error),
        ParamSpec("remote_nodes", "", "the graph's nodes another orchestrator runs, maybe on another host "
                  "(run --only; comma-separated): named in a command-loss trip", read_only=True),
        expected_spec("driver"),
        loop_reader_spec("best_effort"),
    ]


def _hand_script_error(text: str) -> str:
    try:
        parse_hand_script(text)
    except ValueError as e:
        return str(e)
    return ""


def limits_of(v: dict) -> safety.SafetyLimits:
    return safety.SafetyLimits(voltage_limit=v["voltage_limit"], command_timeout=v["command_timeout"],
                               pitch_limit=v["pitch_limit"], yaw_limit=v["yaw_limit"],
                               current_limit=v["current_limit"], stuck_volts=v["stuck_volts"],
                               stuck_time=v["stuck_time"], command_loss_trip=v["command_loss_trip"],
                               brake_time=v["brake_time"], brake_gain=v["brake_gain"],
                               brake_deadband=v["brake_deadband"], brake_model=v["brake_model"]).validate()


def command_source(remote_nodes: str) -> str:
    """The words a command-loss trip adds about where the commands come from (``remote_nodes``: the loop's
    nodes on another host)."""
    quantizer, controller = NODE_NAMES["quantizer"], NODE_NAMES["controller"]
    remote = {n.strip() for n in remote_nodes.split(",")}
    if quantizer in remote:
        return f" from {quantizer}, which runs on the other host: the link to it is down, or that host stopped"
    if controller in remote:
        return (f" from {quantizer}, whose input {controller} runs on the other host: the link to it is down, or "
                f"that host stopped")
    return f" from {quantizer}"
