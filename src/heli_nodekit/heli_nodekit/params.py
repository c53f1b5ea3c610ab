"""One parameter spec per node (in the spirit of generate_parameter_library).

A :class:`ParamSpec` list declares every parameter with its description, range
and read-only flag; :func:`declare` turns it into ``ParameterDescriptor``s.
Live changes go through :class:`LiveParams`: its on-set callback starts from
``successful=True``, validates the whole new snapshot (so cross-parameter
rules see the other parameters' current values) and rejects with a reason
naming the parameter and its range; the node swaps the accepted snapshot in
at its next step boundary, so one step never sees half a change.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any, Callable

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult

__all__ = ["ParamSpec", "declare", "LiveParams", "ParamError"]


#: What a value of each type is called in a refusal.
_KINDS = {float: "a number", int: "an integer", bool: "true or false", str: "text"}


class ParamError(ValueError):
    """A parameter value refused; the message names the parameter and what is allowed."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any  # float, int, bool, str, or a tuple of float/int (an array parameter)
    description: str
    lo: float | None = None  # inclusive bounds, element-wise for arrays
    hi: float | None = None
    read_only: bool = False
    choices: tuple = ()
    length: int | None = None  # required array length
    #: a further rule: the value -> "" (accepted) or why it is refused (e.g. a script's syntax)
    validate: Any = None

    def coerce(self, value) -> Any:
        """A YAML or JSON value as this parameter's declared type (tuples for arrays): a whole number for a
        double is the double and a whole double for an integer the integer (what a person means by 12 or a
        grid's 3.0); any other type is refused (:class:`ParamError`, naming what it needs)."""
        d = self.default
        if isinstance(d, tuple):
            if not isinstance(value, (list, tuple)):
                raise ParamError(f"{self.name} needs a list, e.g. {list(d)}, got {value!r}")
            return tuple(self._coerce_scalar(v, type(d[0]) if d else float) for v in value)
        return self._coerce_scalar(value, type(d))

    def _coerce_scalar(self, v, want: type):
        number = isinstance(v, (int, float)) and not isinstance(v, bool)
        if want is float and number:
            return float(v)
        if want is int and number and float(v).is_integer():
            return int(v)
        if type(v) is not want:
            raise ParamError(f"{self.name} needs {_KINDS.get(want, want.__name__)}, got {v!r}")
        return v

    def check(self, value) -> Any:
        """The value in Python form (tuples for arrays), or :class:`ParamError`."""
        if isinstance(self.default, tuple):
            items = tuple(value)
            if self.length is not None and len(items) != self.length:
                raise ParamError(f"{self.name} needs {self.length} values, got {len(items)}")
            for v in items:
                self._check_scalar(v)
            return tuple(float(v) if isinstance(self.default[0], float) else int(v) for v in items)
        self._check_scalar(value)
        why = self.validate(value) if self.validate is not None else ""
        if why:
            raise ParamError(f"{self.name}: {why}")
        return value

    def allowed(self) -> str:
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"[{lo}, {hi}]"

    def _check_scalar(self, v) -> None:
        if self.choices and v not in self.choices:
            raise ParamError(f"{self.name} must be {self.allowed()}, got {v!r}")
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            if math.isnan(v) or (self.lo is not None and v < self.lo) or (self.hi is not None and v > self.hi):
                raise ParamError(f"{self.name} must be in {self.allowed()}, got {v!r}")


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                            additional_constraints=f"allowed: {spec.allowed()}")
    scalar = spec.default if not isinstance(spec.default, tuple) else None
    finite = spec.lo is not None and spec.hi is not None and math.isfinite(spec.lo) and math.isfinite(spec.hi)
    if finite and isinstance(scalar, float):
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.lo), to_value=float(spec.hi), step=0.0)]
    elif finite and isinstance(scalar, int) and not isinstance(scalar, bool):
        d.integer_range = [IntegerRange(from_value=int(spec.lo), to_value=int(spec.hi), step=0)]
    return d


def declare(node, specs: list[ParamSpec]) -> dict:
    """Declare ``specs`` on ``node``; returns their start-up values (checked)."""
    values = {}
    for s in specs:
        default = list(s.default) if isinstance(s.default, tuple) else s.default
        p = node.declare_parameter(s.name, default, _descriptor(s))
        try:
            values[s.name] = s.check(p.value)
        except ParamError as e:
            raise ParamError(f"start-up value refused: {e}") from None
    return values


class LiveParams:
    """Validated live parameters of one node.

    ``build(values) -> snapshot`` turns a full dict of values into the object
    the node uses (raising ``ValueError`` with a reason if the combination is
    invalid).  ``take()`` returns a newly accepted snapshot once, or ``None``.
    """

    def __init__(self, node, specs: list[ParamSpec], build: Callable[[dict], Any],
                 rule: Callable[[dict, dict], None] | None = None):
        self._specs = {s.name: s for s in specs}
        self._build = build
        self._rule = rule  # (old values, new values) -> raises ParamError: rules across nodes, live only
        self.values = declare(node, specs)
        self.snapshot = build(dict(self.values))
        self._pending = None
        self._changed: dict = {}  # parameter -> value of the changes accepted since the last take()
        #: the changes the last snapshot take() returned carries (parameter -> value)
        self.last_changed: dict = {}
        self._lock = threading.Lock()  # take() may run on another thread (the composed hardware graph's loop)
        #: changes accepted since start (one per successful set, as /parameter_events has one event each)
        self.accepted = 0
        node.add_on_set_parameters_callback(self._on_set)

    def _on_set(self, params) -> SetParametersResult:
        result = SetParametersResult(successful=True)
        mine = [p for p in params if p.name in self._specs]  # never judge others (use_sim_time, ...)
        if not mine:
            return result
        values = dict(self.values)
        try:
            for p in mine:
                values[p.name] = self._specs[p.name].check(p.value)
            if self._rule is not None:
                self._rule(self.values, values)
            snapshot = self._build(values)
        except (ParamError, ValueError, TypeError) as e:
            result.successful = False
            result.reason = str(e)
            return result
        with self._lock:
            self.values = values
            self._pending = snapshot
            self._changed.update({p.name: values[p.name] for p in mine})
            self.accepted += 1
        return result

    def take(self):
        """The snapshot accepted since the last call, or ``None``."""
        with self._lock:
            snap, self._pending = self._pending, None
            if snap is not None:
                self.snapshot = snap
                self.last_changed, self._changed = self._changed, {}
            return snap
