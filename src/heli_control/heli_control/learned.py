"""What an IRLC-family controller has learned -- the critic's and the actor's weights, kappa-hat, zeta-hat -- as a
value, a file and a message (issue 28: a warm start carries it from one run to the next, from sim to the rig).

The networks' shape goes with the weights (the grids' counts and half-ranges, the widths): a warm start onto a
controller configured otherwise is refused in one line, never reshaped.  The file is JSON (``heli-learned/1``)
with every number at full precision.  The message (``/heli/controller/learned``, published every second by the
controller node, so a bag holds the learned state up to its last second) is a Float64MultiArray: kappa-hat,
zeta-hat, the two sizes, the weights row by row, and the stamp of the step they are the state after.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .irlc_params import ControllerConfigError

__all__ = ["Learned", "SCHEMA", "SHAPE_FIELDS", "load", "to_message_data", "from_message_data"]

SCHEMA = "heli-learned/1"
#: The IRLCParams fields that make the networks' shape (read-only after start): a warm start needs them equal.
SHAPE_FIELDS = ("critic_counts", "critic_half_ranges", "width_c", "actor_counts", "actor_half_ranges", "width_a")


@dataclass(frozen=True)
class Learned:
    shape: dict  # SHAPE_FIELDS -> values (tuples for the grids)
    Wc: np.ndarray  # (n_c, 2)
    Wa: np.ndarray  # (n_a, 2)
    kappa: float
    zeta: float
    controller: str = "irlc"
    t: float = math.nan  # the run's time (s) it is the state after
    source: str = ""  # where it came from (a bag, a file, a batch run)

    def check(self, params) -> None:
        """ControllerConfigError (one line) unless ``params`` (IRLCParams) make networks of this shape."""
        for name in SHAPE_FIELDS:
            here, there = _plain(getattr(params, name)), _plain(self.shape[name])
            if here != there:
                raise ControllerConfigError(f"warm start{' from ' + self.source if self.source else ''}: {name} is "
                                            f"{there} there, {here} here: the networks differ (shape read-only)")

    def save(self, path) -> Path:
        doc = {"schema": SCHEMA, "controller": self.controller, "t": None if math.isnan(self.t) else self.t,
               "source": self.source, "shape": {k: _plain(v) for k, v in self.shape.items()},
               "kappa_hat": self.kappa, "zeta_hat": self.zeta, "Wc": self.Wc.tolist(), "Wa": self.Wa.tolist()}
        path = Path(path)
        path.write_text(json.dumps(doc) + "\n")
        return path


def _plain(v):
    return [float(x) if isinstance(x, float) else x for x in v] if isinstance(v, (list, tuple)) else v


def load(path) -> Learned:
    """A learned-state file (``heli-learned/1``); ControllerConfigError naming the file and what is wrong."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
        if doc.get("schema") != SCHEMA:
            raise ValueError(f"not a {SCHEMA} file (schema {doc.get('schema')!r})")
        Wc, Wa = np.array(doc["Wc"], dtype=float), np.array(doc["Wa"], dtype=float)
        shape = {k: tuple(v) if isinstance(v, list) else v for k, v in doc["shape"].items()}
        if set(shape) != set(SHAPE_FIELDS) or Wc.ndim != 2 or Wa.ndim != 2 or Wc.shape[1:] != (2,) \
                or Wa.shape[1:] != (2,):
            raise ValueError("the shape or the weights' arrays are malformed")
        kappa, zeta = float(doc["kappa_hat"]), float(doc["zeta_hat"])
        if not (np.all(np.isfinite(Wc)) and np.all(np.isfinite(Wa)) and math.isfinite(kappa) and math.isfinite(zeta)):
            raise ValueError("a weight or an estimate is not finite")
        t = doc.get("t")
        return Learned(shape, Wc, Wa, kappa, zeta, str(doc.get("controller", "irlc")),
                       math.nan if t is None else float(t), str(path))
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ControllerConfigError(f"warm start {path}: {e}") from None


def to_message_data(kappa: float, zeta: float, Wc: np.ndarray, Wa: np.ndarray) -> list[float]:
    """The message's values before its stamp."""
    return [float(kappa), float(zeta), float(len(Wc)), float(len(Wa)), *Wc.ravel().tolist(), *Wa.ravel().tolist()]


def from_message_data(values) -> tuple[float, float, np.ndarray, np.ndarray]:
    """``(kappa, zeta, Wc, Wa)`` from a message's values (before its stamp); ValueError if malformed."""
    v = np.asarray(values, dtype=float)
    if v.size < 4 or not np.all(np.isfinite(v)):
        raise ValueError("a learned-state message needs kappa, zeta, the sizes and finite weights")
    n_c, n_a = int(v[2]), int(v[3])
    if v[2] != n_c or v[3] != n_a or n_c < 1 or n_a < 1 or v.size != 4 + 2 * (n_c + n_a):
        raise ValueError(f"a learned-state message of {v.size} values cannot hold {v[2]:g} + {v[3]:g} weights")
    return float(v[0]), float(v[1]), v[4:4 + 2 * n_c].reshape(n_c, 2), v[4 + 2 * n_c:].reshape(n_a, 2)
