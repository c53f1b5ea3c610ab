"""Warm starts (issue 28): the learned state a bag holds (its last /heli/controller/learned), or a file, for
``heli batch|run --warm-start BAG|FILE``."""

from __future__ import annotations

import time
from pathlib import Path

__all__ = ["learned_from_bag", "warm_start", "warm_start_file"]


def learned_from_bag(bag):
    """The last learned state ``bag`` holds, with the networks' shape from its controller's parameter snapshot;
    ControllerConfigError (one line) if it has none."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from heli_bag.storage import iter_messages, read_parameters
    from heli_control.irlc_params import ControllerConfigError
    from heli_control.learned import SHAPE_FIELDS, Learned, from_message_data
    from heli_msgs_py.interface import NODE_NAMES, TOPICS

    last = None
    for _topic, _log, _pub, data in iter_messages(Path(bag), [TOPICS["controller_learned"]]):
        last = data
    ctl = read_parameters(Path(bag)).get(NODE_NAMES["controller"], {})
    if last is None or not ctl:
        raise ControllerConfigError(f"warm start {bag}: the bag holds no learned state (no "
                                    f"{TOPICS['controller_learned']}: a PD run, or a bag from before it)")
    values = list(deserialize_message(last, Float64MultiArray).data)
    try:
        kappa, zeta, Wc, Wa = from_message_data(values[:-2])
    except ValueError as e:
        raise ControllerConfigError(f"warm start {bag}: {e}") from None
    stamp = values[-2] + values[-1] * 1e-9
    shape = {k: tuple(ctl[k]) if isinstance(ctl[k], list) else ctl[k] for k in SHAPE_FIELDS}
    return Learned(shape, Wc, Wa, kappa, zeta, str(ctl.get("controller", "irlc")), stamp,
                   f"{bag} (stamp {stamp:.3f} s)")


def warm_start(text: str):
    """``BAG|FILE`` -> the learned state (heli_control.learned.Learned)."""
    from heli_control.learned import load

    p = Path(text)
    return learned_from_bag(p) if p.is_dir() or p.suffix == ".mcap" else load(p)


def warm_start_file(text: str) -> str:
    """``BAG|FILE`` as a file the controller node reads (``warm_start``): a file as its absolute path, a bag's
    learned state written to ``runs/warm-start-<time>.json`` (kept: the run's parameter snapshot names it)."""
    from .paths import runs_dir

    learned = warm_start(text)
    if not (Path(text).is_dir() or Path(text).suffix == ".mcap"):
        return str(Path(text).resolve())
    out = runs_dir()
    out.mkdir(parents=True, exist_ok=True)
    return str(learned.save(out / f"warm-start-{time.strftime('%Y%m%d-%H%M%S')}.json").resolve())
